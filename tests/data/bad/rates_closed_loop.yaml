name: turn rates on a servoed platform
gyro: {preset: OG1, mode: rate}
motion:
  duration: 40 s
  file: ../turn_rates.csv
ins:
  model: single_axis
run: {model: ode}
