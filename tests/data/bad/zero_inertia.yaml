name: x
gyro:
  preset: OG1
  B: 0 kg*m^2
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
