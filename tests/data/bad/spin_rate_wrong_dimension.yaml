name: x
gyro:
  preset: OG1
  spin_rate: 70 kg
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
