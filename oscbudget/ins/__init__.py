"""INS error propagation in numpy, no compiled code: the platform error models as linear
systems (`linear`), the gyro's datasheet error terms as their states (`errors`) and Kalman
aiding (`kalman`). The compiled platform passes are the engine's (engine.schuler, the seed's
single-axis loop; engine.platform, every sample's platform and filter)."""
