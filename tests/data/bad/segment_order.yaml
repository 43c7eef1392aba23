name: segment ends before it starts
gyro: {preset: OG1}
motion:
  duration: 60 s
  segments:
    - {until: 30 s, a_z: 1 g}
    - {until: 20 s, a_z: 4 g}
    - {until: 60 s, a_z: 1 g}
