name: x
gyro:
  preset: OG1
  x_c: {dist: normal, mean: 3 um, sd: .inf}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
