# A tactical missile: 15 g boost for 6 s, glide with lateral manoeuvres, two minutes in all.
# The specific force comes from missile-boost.csv (units in its header). OG3-class gyro,
# displacement mode, with its build tolerances dispersed.
name: Missile boost-glide, OG3 displacement gyro
gyro:
  preset: OG3
  mode: displacement
  x_c: {dist: normal, mean: 2 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.5 um}
  damping_ratio: {dist: lognormal, median: 1.0e-4, gsd: 1.3}
motion:
  duration: 120 s
  file: missile-boost.csv
  vibration:
    - {axis: z, type: sine, amplitude: {dist: uniform, low: 0.1 g, high: 0.5 g}, frequency: 35.2 Hz}
ins:
  initial_tilt: {dist: normal, mean: 0 rad, sd: 50 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 100 ug}
run: {samples: 2000, seed: 11, output_step: 0.5 s}
