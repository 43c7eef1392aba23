"""Gyro models. `params` holds the derived constants and scale factors (numpy);
`analytic` the closed-form envelope of the linear equation (numba, one piece at a time).

Imported before any kernel that reads a gyro module (gyro.analytic's, the engines',
vibration's) is defined, so numba's cache of the package's kernels is checked against their
sources here (oscbudget.compiled)."""

from oscbudget.compiled import keep_cache_true

keep_cache_true()
