# A fighter's climb and turn with an OG1-class rate gyro on a vertical-indicating platform.
# Build tolerances, the manoeuvre's g levels and timing, and engine vibration are dispersed.
name: OG1 fighter climb and turn
gyro:
  preset: OG1
  mode: rate
  A: {dist: tolerance, nominal: 6.32e-6 kg*m^2, tol: 0.05e-6 kg*m^2}
  B: {dist: tolerance, nominal: 69.76e-6 kg*m^2, tol: 0.2e-6 kg*m^2}
  C: {dist: tolerance, nominal: 65.76e-6 kg*m^2, tol: 0.2e-6 kg*m^2}
  damping_ratio: {dist: uniform, low: 1.0e-3, high: 1.6e-3}
  x_c: {dist: normal, mean: 3 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.3 um}
motion:
  duration: 30 min
  segments:
    - {until: 60 s, a_z: 1 g}
    - {until: {dist: uniform, low: 90 s, high: 110 s}, a_z: {dist: normal, mean: 4 g, sd: 0.3 g}, a_x: 0.5 g, ramp: 2 s}
    - {until: 400 s, a_z: 1 g, a_y: 0.2 g, ramp: 2 s}
    - {until: 460 s, a_z: {dist: uniform, low: 5 g, high: 7 g}, a_y: 2 g, ramp: 1.5 s}
    - {until: 30 min, a_z: 1 g, ramp: 1.5 s}
  vibration:
    - {axis: z, type: sine, amplitude: {dist: lognormal, median: 0.05 g, gsd: 1.5}, frequency: 70 Hz}
    - {axis: x, type: sine, amplitude: 0.02 g, frequency: 140 Hz}
ins:
  model: single_axis
  latitude: 45 deg
  initial_tilt: {dist: normal, mean: 0 rad, sd: 20 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 50 ug}
run: {samples: 4000, seed: 7, model: analytic, output_step: 1 s}
limits:
  - {metric: ins.position_error_peak, percentile: 95, max: 2 km, confidence: 0.9}
