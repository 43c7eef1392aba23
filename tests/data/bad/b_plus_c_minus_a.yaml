name: B + C - A <= 0
gyro:
  preset: OG1
  A: 200e-6 kg*m^2
motion:
  duration: 10 s
  segments:
    - {until: 10 s, a_z: 1 g}
