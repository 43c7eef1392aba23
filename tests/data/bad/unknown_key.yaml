name: typo
gyro:
  preset: OG1
  x_cc: 3 um
motion:
  duration: 10 s
  segments:
    - {until: 10 s, a_z: 1 g}
