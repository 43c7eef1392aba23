name: a motion file that is some other file
gyro: {preset: OG1}
motion:
  duration: 10 s
  file: secret.csv
