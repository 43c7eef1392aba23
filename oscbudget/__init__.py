"""oscbudget: Monte-Carlo error budgets for the oscillogyro in an inertial navigation system."""

from oscbudget.compiled import keep_cache_true

__version__ = "0.1.0"

keep_cache_true()  # before any kernel is loaded from numba's cache (oscbudget.compiled)
