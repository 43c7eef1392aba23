name: servo as a distribution
gyro: {preset: OG3}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
ins:
  servo_bandwidth: {dist: normal, mean: 5 rad/s, sd: 1 rad/s}
