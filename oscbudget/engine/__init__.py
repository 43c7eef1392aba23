"""Compiled passes over samples: the analytic tier (analytic) and the full-ODE tier (ode).

No kernel of the package sets numba's fastmath: under "contract" LLVM forms fused
multiply-adds where the shape of the code lets it, so a change of shape that keeps every
operation and its order (a loop split in two, a sum taken in a pass of its own) moved the
ODE tier's last bits. Without it every operation is IEEE's own, and a kernel's numbers are
those its source writes, however the compiler vectorises it. The guard below keeps a
fastmath function compiled elsewhere in the process (a user's, a benchmark's probe) from
lending its fused helpers to the package's kernels (oscbudget.compiled).
"""

from oscbudget.compiled import keep_fastmath_apart

keep_fastmath_apart()
