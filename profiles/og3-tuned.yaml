# OG3 of the seed's Table 1, the only tuned one (p - omega = +0.013 rad/s), in displacement
# mode with the seed's zeta = 1e-4: read open loop its unbalance transient decays in
# ln(20)/(zeta p) = 136 s, turning between the output axes at p - omega (up to 0.13 rad/s
# over the stiffness tolerance below). On the servoed platform (the default) the step's
# error stays as a tilt. The seed's own scenario: at rest, then 1 g along the spin axis.
name: OG3 tuned, seed's 1 g case
gyro:
  preset: OG3
  mode: displacement
  x_c: {dist: normal, mean: 3 um, sd: 0.5 um}
  stiffness: {dist: tolerance, nominal: 0.780 N*m/rad, tol: 0.002 N*m/rad}
motion:
  duration: 1 h
  start: rest
  segments:
    - {until: 1 h, a_z: 1 g}
ins:
  model: single_axis
run: {samples: 1000, seed: 3, output_step: 1 s, design: sobol}
