name: a column given twice
gyro: {preset: OG1}
motion:
  duration: 10 s
  file: twice.csv
