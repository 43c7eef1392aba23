name: outage ends before it starts
gyro: {preset: OG1}
motion:
  duration: 10 min
  segments: [{until: 10 min, a_z: 1 g}]
ins:
  model: two_axis
  aiding:
    position_fix: {every: 60 s, sigma: 10 m}
    outages:
      - {start: 300 s, end: 200 s}
      - {start: 1 h}
