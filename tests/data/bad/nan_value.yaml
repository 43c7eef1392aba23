name: nan
gyro: {preset: OG1, x_c: .nan}
motion: {duration: 1 s, segments: [{until: 1 s, a_z: 1 g}]}
