name: x
gyro: {preset: OG1}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
  vibration:
    - {axis: z, type: random, psd: [[100 Hz, 0.01 g^2/Hz]]}
