name: x
gyro: [OG1, OG2]
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
