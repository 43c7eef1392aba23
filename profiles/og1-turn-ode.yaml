# The ODE tier: OG1 in rate mode through a 3 g pull-up given as a CSV history of specific
# force and of the residual turn rate (0.05 deg/s) its platform's servo leaves while it
# follows the manoeuvre. Only the full-ODE tier takes turn rates; it integrates the seed's
# eq. (2) in full for every sample (run.model: ode). The indicated error is the reading less
# the true rate: mostly the rate gyro's lag (it settles at zeta p, about 0.5 1/s).
name: OG1 pull-up, full ODE tier
gyro:
  preset: OG1
  mode: rate
  x_c: {dist: normal, mean: 3 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.3 um}
  damping_ratio: {dist: uniform, low: 1.0e-3, high: 1.6e-3}
motion:
  duration: 40 s
  start: steady
  file: og1-turn.csv
ins:
  model: single_axis
  platform_loop: open    # the case turns with the CSV's rates, as on a rate table: no servo
  initial_tilt: {dist: normal, mean: 0 rad, sd: 20 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 50 ug}
run: {samples: 256, seed: 3, model: ode, output_step: 0.5 s}
