"""Studies that simulate again, on the run's own samples or on samples of their own: the budget
table by contributor (`breakdown`), the gyro's datasheet (`datasheet`), the sample traces a
report draws (`traces`), and the seed paper's tables (`paper`)."""
