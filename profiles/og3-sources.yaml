# The error sources a gyro's datasheet lists beside the unbalance, on the OG3-class tuned
# rate gyro of og3-navigator.yaml, each given as a build tolerance (issue 36):
# - angular vibration of the case at twice the spin rate (441.8 rad/s = 70.3 Hz for OG3),
#   which reads as a steady rate of |C - A - B| / (2 (B + C - A)) = 0.130 of its amplitude
#   (11.9 deg/h per urad), its direction set by the spin phase;
# - the hinge's translational compliance, anisoelastic: m^2 (c_z - c_r) / H_eff per f_Z f_perp,
#   here 0.08 deg/h/g^2 at the nominal 0.5e-7 m/N of anisotropy;
# - temperature: a 5 K warm-up over the first 20 minutes, the damping's +0.24 %/K and the
#   hinge modulus' -2.5e-4/K (the scale factor's -2400 ppm/K, the output axis' -2.3 deg/K)
#   and an offset z_c that moves with it;
# - the spin motor's hunting, up to 0.05 % at 1 Hz, its phase drawn per sample: it detunes
#   the rotor by (dp/domega - 1) omega h (-0.046 rad/s for OG3 at 0.05 %) and, read through
#   the servoed platform, scales the drift by parts per million.
# `oscbudget datasheet profiles/og3-sources.yaml` states each as a coefficient; a run's
# budget table shows what each contributes to the navigation error.
name: OG3 datasheet error sources
gyro:
  preset: OG3
  mode: rate
  damping_ratio: 1.3e-3
  x_c: {dist: normal, mean: 2 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.2 um}
  compliance:
    axial: {dist: uniform, low: 1.0e-7 m/N, high: 2.0e-7 m/N}   # along the spin axis
    radial: 1.0e-7 m/N                                          # along the bar
  temperature_coefficients:
    damping: 0.24 %/K
    stiffness: -2.5e-4 /K
    z_c: {dist: normal, mean: 0 nm/K, sd: 5 nm/K}
  spin_hunting: {amplitude: {dist: uniform, low: 0 %, high: 0.05 %}, frequency: 1 Hz}
motion:
  duration: 1 h
  segments:
    - {until: 5 min, a_z: 1 g}
    - {until: 8 min, a_z: 1.15 g, a_x: 0.25 g, ramp: 10 s}     # take-off roll and climb
    - {until: 40 min, a_z: 1 g, ramp: 10 s}
    - {until: 43 min, a_z: 1.2 g, a_y: 0.35 g, ramp: 5 s}      # a rate-one turn
    - {until: 1 h, a_z: 1 g, ramp: 5 s}
  temperature:
    - {until: 21 min, dT: 5 K, ramp: 20 min}                    # the warm-up from calibration
    - {until: 1 h, dT: 5 K}
  vibration:
    - {axis: x, type: sine, amplitude: {dist: uniform, low: 0 nrad, high: 4 nrad}, frequency: 441.8 rad/s}
ins:
  model: two_axis
  latitude: 52 deg
  gyro_x_axis: east
  initial_tilt: {dist: normal, mean: 0 rad, sd: 10 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 30 ug}
run: {samples: 500, seed: 11, output_step: 2 s}
limits:
  - {metric: ins.position_error_peak, percentile: 95, max: 10 km, confidence: 0.9}
