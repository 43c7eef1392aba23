name: random vibration whose PSD frequencies go back
gyro: {preset: OG3}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
  vibration:
    - {axis: z, type: random, psd: [[40 Hz, 0.002 g^2/Hz], [20 Hz, 0.002 g^2/Hz]]}
