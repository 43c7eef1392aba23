name: x
gyro:
  preset: OG1
  x_c: {dist: normal, mean: 3 um, sd: -1 um}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
