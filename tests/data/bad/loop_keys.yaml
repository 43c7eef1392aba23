name: platform-loop keys that do not fit
gyro: {preset: OG3}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
ins:
  platform_loop: closd
  servo_bandwidth: 2 m
