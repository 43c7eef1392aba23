name: negative inertia
gyro:
  preset: OG1
  A: -6.32e-6 kg*m^2
motion:
  duration: 10 s
  segments:
    - {until: 10 s, a_z: 1 g}
