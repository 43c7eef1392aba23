name: a servo bandwidth on an open loop
gyro: {preset: OG3}
motion:
  duration: 10 s
  segments: [{until: 10 s, a_z: 1 g}]
ins:
  platform_loop: open
  servo_bandwidth: 1 Hz
