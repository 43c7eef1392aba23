name: a motion file that never ends
gyro: {preset: OG1}
motion:
  duration: 10 s
  file: /dev/zero
