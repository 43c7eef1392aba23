name: !!python/object/apply:os.system ["echo hi"]
gyro: {preset: OG1}
motion: {duration: 1 s, segments: [{until: 1 s}]}
