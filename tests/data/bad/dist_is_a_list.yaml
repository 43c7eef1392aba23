name: a list where a distribution name belongs
gyro:
  preset: OG1
  A: {dist: [normal], mean: 6.32e-6 kg*m^2, sd: 1e-8 kg*m^2}
motion: {duration: 1 s, segments: [{until: 1 s, a_z: 1 g}]}
limits:
  - {metric: [ins.tilt_peak], percentile: 95, max: 1 mrad}
