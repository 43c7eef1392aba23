# A navigation-grade instrument as its datasheet states it: the OG3-class tuned rate gyro
# (zeta = 1.3e-3) with its unbalance, and beside it the error terms a gyro specification
# lists (IEEE Std 813 and 952): bias, turn-on bias, angle random walk, bias instability,
# rate random walk, scale factor, input-axis misalignment and output quantisation, and the
# accelerometers' scale factor and misalignment beside their bias and noise. A two-hour
# flight on a local-level platform at 52 deg N with position fixes every 60 s and a
# 20-minute outage. `oscbudget datasheet profiles/og3-navigator.yaml` prints the gyro's
# coefficients, these terms, and the Allan deviation of its reading with the terms read
# back from it.
name: OG3 navigator, datasheet error terms, aided
gyro:
  preset: OG3
  mode: rate
  damping_ratio: 1.3e-3
  x_c: {dist: normal, mean: 2 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.2 um}
  errors:
    bias: {dist: normal, mean: 0 deg/h, sd: 0.01 deg/h}        # unit to unit, after calibration
    turn_on_bias: 0.005 deg/h                                  # 1 sigma, run to run
    arw: 0.002 deg/sqrt(h)                                     # = 0.12 deg/h/sqrt(Hz)
    bias_instability: {sigma: 0.004 deg/h, correlation_time: 10 min}
    rrw: 0.003 deg/h/sqrt(h)
    scale_factor: {dist: normal, mean: 0 ppm, sd: 50 ppm}
    misalignment: {dist: normal, mean: 0 arcsec, sd: 20 arcsec}
    quantisation: 0.05 arcsec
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
  accelerometer_scale_factor: {dist: normal, mean: 0 ppm, sd: 100 ppm}
  accelerometer_misalignment: {dist: normal, mean: 0 arcsec, sd: 20 arcsec}
  aiding:
    position_fix: {every: 60 s, sigma: 10 m}
    outages:
      - {start: 60 min, end: 80 min}
run: {samples: 1000, seed: 7, output_step: 2 s}
limits:
  - {metric: nav.aided_position_error_peak, percentile: 95, max: 600 m, confidence: 0.9}
  - {metric: ins.position_error_peak, percentile: 95, max: 10 km, confidence: 0.9}
