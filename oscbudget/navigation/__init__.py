"""The navigation stage: the platform error model (ins.linear) driven by the gyro tier's
output, and Kalman aiding (ins.kalman), for a block of samples at once.

`plan` is made once per run (the filter's covariance and gain are shared by every sample);
`flight` takes one block of samples' gyro outputs through it; `consistency` sums each
sample's NEES per block and tests the filter over the run's samples."""
