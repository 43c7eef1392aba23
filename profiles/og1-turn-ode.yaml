# The ODE tier: OG1 in rate mode on its servoed platform through a 3 g pull-up given as a CSV
# history of specific force. The full-ODE tier integrates the seed's eq. (2) for every sample
# with the platform turning at its servo's rate (run.model: ode), and runs the analytic tier
# on the same samples as its judge (tier_agreement in summary.json). OG1 is detuned by
# -25.9 rad/s: its servo's cross-coupling and its 12 rad/s default bandwidth decide how much of
# each force step the platform keeps.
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
  initial_tilt: {dist: normal, mean: 0 rad, sd: 20 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 50 ug}
run: {samples: 256, seed: 3, model: ode, output_step: 0.5 s}
