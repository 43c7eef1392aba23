name: many problems at once
gyro:
  preset: OG4
  mode: rat
  damping_ratio: {dist: normal, mean: 1e-4, sd: -1}
motion:
  duration: 10 s
  segments:
    - {until: 10 s, a_z: 1 g}
  vibration:
    - {axis: q, type: sine, amplitude: 1 g, frequency: 70 Hz}
run: {samples: 10, seed: -1, design: halton}
limits:
  - {metric: ins.position_eror_peak, percentile: 95, max: 50 m}
