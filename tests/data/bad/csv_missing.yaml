name: missing csv
gyro: {preset: OG3}
motion: {duration: 2 s, file: nowhere.csv}
