"""The Monte-Carlo run: the stages chained over blocks of samples (`run`), the gyro stage over
a block (`tiers`, which reads the profile), where the finished chunks live (`chunks`), where
they are computed (`execution`) and how much memory a block may take (`memory`)."""
