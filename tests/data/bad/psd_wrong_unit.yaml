name: random vibration with a PSD in g, not g^2/Hz, and a sine key
gyro: {preset: OG3}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
  vibration:
    - {axis: x, type: random, amplitude: 1 g,
       psd: [[20 Hz, 0.002 g], [2000 Hz, 0.002 g^2/Hz]]}
