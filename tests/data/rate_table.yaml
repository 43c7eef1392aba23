# OG1 in rate mode on a rate table (the case turned at the CSV's rate_y, no servo): the ODE
# tier only; the indicated error is the reading less the true rate.
name: OG1 on a rate table
gyro:
  preset: OG1
  mode: rate
  x_c: {dist: normal, mean: 3 um, sd: 1 um}
  damping_ratio: {dist: uniform, low: 1.0e-3, high: 1.6e-3}
motion:
  duration: 40 s
  start: steady
  file: turn_rates.csv
ins:
  model: single_axis
  platform_loop: open
run: {samples: 64, seed: 3, model: ode, output_step: 0.5 s}
