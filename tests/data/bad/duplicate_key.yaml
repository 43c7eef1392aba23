name: dup
name: again
gyro: {preset: OG1}
motion: {duration: 1 s, segments: [{until: 1 s}]}
