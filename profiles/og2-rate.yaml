# OG2 of the seed's Table 1 as a rate gyro (zeta = 1.3e-3), strapped to a platform through
# a 10-minute flight with a 2 g pull-up. OG2 is detuned by p_d - omega = -7.7 rad/s: its rate scale factor
# is set by the detuning, not by the damping, so its rate errors are far above the seed's.
name: OG2 rate gyro, 2 g pull-up
gyro:
  preset: OG2
  mode: rate
  x_c: {dist: tolerance, nominal: 3 um, tol: 1.5 um, sigma: 3}
  z_c: {dist: tolerance, nominal: 0 um, tol: 0.5 um, sigma: 3}
  spin_rate: {dist: tolerance, nominal: 296.5 rad/s, tol: 0.1 rad/s}
motion:
  duration: 10 min
  segments:
    - {until: 120 s, a_z: 1 g}
    - {until: 150 s, a_z: 2 g, a_x: 0.3 g, ramp: 3 s}
    - {until: 10 min, a_z: 1 g, ramp: 3 s}
ins:
  initial_tilt: {dist: normal, mean: 0 rad, sd: 10 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 30 ug}
run: {samples: 2000, seed: 2, output_step: 1 s}
limits:
  - {metric: ins.position_error_peak, percentile: 95, max: 93 m, confidence: 0.9}
