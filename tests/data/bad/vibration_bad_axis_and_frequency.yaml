name: x
gyro: {preset: OG1}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
  vibration:
    - {axis: w, type: sine, amplitude: 0.1 g, frequency: 70 Hz}
    - {axis: z, type: sine, amplitude: 0.1 g, frequency: -70 Hz}
