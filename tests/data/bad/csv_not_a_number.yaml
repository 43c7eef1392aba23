name: x
gyro: {preset: OG1}
motion:
  duration: 10 s
  file: not_a_number.csv
