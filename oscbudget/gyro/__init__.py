"""The oscillogyro's physics in numpy, no compiled code: the derived constants and scale
factors (`params`), the platform loop (`loop`), the demodulator (`demod`) and the physical
checks of a gyro's parameters (`checks`). The compiled equations of motion are the engine's
(engine.gyro_analytic, engine.gyro_ode)."""
