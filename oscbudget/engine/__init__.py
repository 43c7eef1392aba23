"""The compiled engine: every numba module of the package. The analytic tier's pass
(analytic) over the gyro's closed-form envelope (gyro_analytic), the full-ODE tier's
(ode) over the hinge equation (gyro_ode), both through the seed's Schuler loop (schuler) and
the exact integrals of exponential polynomials (expoly); the platform and filter pass
(platform); numpy's per-sample streams seeded in compiled code (seeding); vibration in closed
form (vibration); the loops over samples spread over threads (threads); the named bundles
the kernels take (bundles), and numba's cache guard (cache).

No kernel of the package sets numba's fastmath: under "contract" LLVM forms fused
multiply-adds where the shape of the code lets it, so a change of shape that keeps every
operation and its order (a loop split in two, a sum taken in a pass of its own) moved the
ODE tier's last bits. Without it every operation is IEEE's own, and a kernel's numbers are
those its source writes, however the compiler vectorises it.

The kernels inline code from other modules (gyro_ode, schuler, expoly) and freeze constants
of gyro.demod, so numba's cache of them is checked against those modules' sources here,
before any kernel module of the package is imported (every one is oscbudget.engine.<name>)
and so before any kernel is loaded (oscbudget.engine.cache).
"""

from oscbudget.engine.cache import keep_cache_true

keep_cache_true()
