name: short
gyro: {preset: OG3}
motion:
  duration: 1 ms
  segments: [{until: 1 ms, a_z: 1 g}]
run: {samples: 2}
