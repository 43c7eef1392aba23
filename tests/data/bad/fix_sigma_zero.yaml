name: x
gyro: {preset: OG1}
motion:
  duration: 10 min
  segments: [{until: 10 min, a_z: 1 g}]
ins:
  aiding:
    position_fix: {every: 60 s, sigma: 0 m}
