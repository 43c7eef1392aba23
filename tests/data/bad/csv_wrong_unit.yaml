name: x
gyro: {preset: OG1}
motion:
  duration: 10 s
  file: wrong_unit.csv
