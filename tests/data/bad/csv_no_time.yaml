name: x
gyro: {preset: OG1}
motion:
  duration: 10 s
  file: no_time.csv
