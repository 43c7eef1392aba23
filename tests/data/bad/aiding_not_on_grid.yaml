name: fixes off the output grid
gyro: {preset: OG1}
motion:
  duration: 10 min
  segments: [{until: 10 min, a_z: 1 g}]
ins:
  model: two_axis
  aiding:
    position_fix: {every: 45 s, sigma: 10 m}
    velocity_fix: {every: 60 s, sigma: -1 m/s}
run: {output_step: 10 s}
