name: a negative servo bandwidth
gyro: {preset: OG3}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
ins:
  servo_bandwidth: -2 rad/s
