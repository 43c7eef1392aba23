name: x
gyro:
  preset: OG1
  x_c: {dist: lognormal, median: 3 um, gsd: 0.5}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
