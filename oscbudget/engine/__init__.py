"""Compiled passes over samples: the analytic tier (analytic) and the full-ODE tier (ode).

No kernel of the package sets numba's fastmath: under "contract" LLVM forms fused
multiply-adds where the shape of the code lets it, so a change of shape that keeps every
operation and its order (a loop split in two, a sum taken in a pass of its own) moved the
ODE tier's last bits. Without it every operation is IEEE's own, and a kernel's numbers are
those its source writes, however the compiler vectorises it.

The kernels here inline code from other modules (gyro, ins.schuler, expoly), so numba's
cache of them is checked against those modules' sources before any is loaded
(oscbudget.compiled).
"""

from oscbudget.compiled import keep_cache_true

keep_cache_true()
