name: bad csv
gyro: {preset: OG3}
motion: {duration: 2 s, file: not_monotonic.csv}
