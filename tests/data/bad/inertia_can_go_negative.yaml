name: a normal that reaches zero
gyro:
  preset: OG1
  A: {dist: normal, mean: 6.32e-6 kg*m^2, sd: 3e-6 kg*m^2}
motion: {duration: 1 s, segments: [{until: 1 s, a_z: 1 g}]}
