name: x
gyro: {preset: OG1}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
run: {samples: many}
