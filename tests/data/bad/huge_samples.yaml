name: huge
gyro: {preset: OG1}
motion: {duration: 1 s, segments: [{until: 1 s, a_z: 1 g}]}
run: {samples: 1000000000000}
