name: two-axis keys on a single-axis platform
gyro: {preset: OG1}
motion:
  duration: 2 h
  segments: [{until: 2 h, a_z: 1 g}]
ins:
  gyro_x_axis: east
  accelerometer_noise: 20 ug/s
  aiding: {positon_fix: {every: 60 s, sigma: 10 m}}
run: {output_step: 120 s}
