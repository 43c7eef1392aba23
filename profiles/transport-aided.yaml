# A two-hour transport flight on a local-level two-axis platform at 52 deg N, with an OG3-class
# rate gyro (tuned, zeta = 1.3e-3) whose case X axis points east. Radio position fixes every
# 60 s (10 m per axis) aid the platform through a Kalman filter; a 20-minute outage over the
# sea shows the error growing on the free platform and the filter pulling it back. The same
# platform with a spinning-wheel gyro of the same H and unbalance is the conventional contrast.
name: OG3 transport, two-axis platform, aided
gyro:
  preset: OG3
  mode: rate
  damping_ratio: 1.3e-3
  x_c: {dist: normal, mean: 2 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.2 um}
motion:
  duration: 2 h
  segments:
    - {until: 5 min, a_z: 1 g}
    - {until: 8 min, a_z: 1.15 g, a_x: 0.25 g, ramp: 10 s}     # take-off roll and climb
    - {until: 50 min, a_z: 1 g, ramp: 10 s}
    - {until: 53 min, a_z: 1.2 g, a_y: 0.35 g, ramp: 5 s}      # a rate-one turn
    - {until: 110 min, a_z: 1 g, ramp: 5 s}
    - {until: 2 h, a_z: 1 g, a_x: -0.1 g, ramp: 20 s}          # descent
ins:
  model: two_axis
  latitude: 52 deg
  gyro_x_axis: east
  initial_tilt: {dist: normal, mean: 0 rad, sd: 10 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 30 ug}
  accelerometer_noise: 10 ug/sqrt(Hz)
  aiding:
    position_fix: {every: 60 s, sigma: 10 m}
    outages:
      - {start: 60 min, end: 80 min}
run: {samples: 1000, seed: 5, output_step: 2 s}
limits:
  - {metric: nav.aided_position_error_peak, percentile: 95, max: 150 m, confidence: 0.9}
  - {metric: ins.position_error_peak, percentile: 95, max: 20 km, confidence: 0.9}
