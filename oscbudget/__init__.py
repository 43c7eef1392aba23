"""oscbudget: Monte-Carlo error budgets for the oscillogyro in an inertial navigation system."""

__version__ = "0.1.0"
