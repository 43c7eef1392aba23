name: x
gyro: {preset: OG1}
motion:
  duration: 5 m
  segments: [{until: 10 s, a_z: 1 g}]
