# OG1 of the seed's Table 1 in displacement mode, the seed's own case: the gyro at rest,
# then a 1 g -> 4 g step along the spin axis, build tolerances dispersed about Table 1.
name: OG1 4 g step (the seed's case, dispersed)
gyro:
  preset: OG1
  mode: displacement
  x_c: {dist: normal, mean: 3 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.3 um}
  damping_ratio: {dist: uniform, low: 0.8e-4, high: 1.2e-4}
motion:
  duration: 600 s
  start: steady
  segments:
    - {until: 10 s, a_z: 1 g}
    - {until: 60 s, a_z: 4 g}
    - {until: 600 s, a_z: 1 g}
ins:
  model: single_axis
  initial_tilt: {dist: normal, mean: 0 rad, sd: 20 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 50 ug}
run: {samples: 2000, seed: 1, model: analytic, output_step: 1 s}
