name: wrong unit
gyro:
  preset: OG1
  x_c: 3 kg
motion:
  duration: 10 s
  segments:
    - {until: 10 s, a_z: 4 m/s}
