"""Gyro models. `params` holds the derived constants and scale factors (numpy);
`analytic` the closed-form envelope of the linear equation (numba, one piece at a time)."""
