name: a servo too fast for the demodulator
gyro: {preset: OG3}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
ins:
  servo_bandwidth: 5 Hz
