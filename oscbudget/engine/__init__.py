"""Compiled passes over samples: the analytic tier (analytic) and the full-ODE tier (ode)."""
