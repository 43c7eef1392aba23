name: x
gyro:
  preset: OG1
  damping_ratio: {dist: uniform, low: 2e-3, high: 1e-3}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
