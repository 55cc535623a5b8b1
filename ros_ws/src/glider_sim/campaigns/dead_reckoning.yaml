# The observer's dead reckoning against the Slocum/Spray constant-angle-of-attack method
# over 200 mismatched runs (bench/dead_reckoning.py's mismatch run as a distribution): 10
# min of ROGUE from the 45 deg dive on the 30 deg dive with the sawtooth's onboard settings
# (the extended observer with state noise, integral action, the LQR from t = 0), the
# controller on the true state so that both methods judge the same flight; the true
# vehicle's K_L, K_D, K_M and added masses each U(0.8, 1.2) of the file, the applied inputs
# biased by N(0, the actuator noise std) each.
#   python -m glider_sim campaign <this file> --out runs/dead-reckoning
campaign: 1
name: dead reckoning, 20 % mismatch
mission: section4
runs: 200
seed: 5
duration: 600.0
params_files: ['{glider_control/config/sawtooth.yaml}']
parameters:
  simulator:lockstep.feedback: truth
  controller:feedback: truth
draw:
  simulator:mismatch.K_L: {uniform: [0.8, 1.2]}
  simulator:mismatch.K_D: {uniform: [0.8, 1.2]}
  simulator:mismatch.K_M: {uniform: [0.8, 1.2]}
  simulator:mismatch.added_mass: {uniform: [0.8, 1.2]}
  bias_u1:
    normal: [0.0, 0.001]
    sets: ['simulator:actuator.bias[0]']
  bias_u3:
    normal: [0.0, 0.001]
    sets: ['simulator:actuator.bias[1]']
  bias_u4:
    normal: [0.0, 1.0e-5]
    sets: ['simulator:actuator.bias[2]']
success:
  glide_within: 1.0
  speed_within: 0.01
  by: 400.0
metrics: [glide_angle_deg, speed, glide_error_deg, speed_error, dr_error_observer_m,
          dr_rms_observer_m, dr_error_slocum_m, dr_rms_slocum_m, dr_error_ratio, x_travelled_m,
          t_end, lost, observer_resets]
plot:
  kind: histogram
  columns: [dr_error_observer_m, dr_error_slocum_m]
  ratio: dr_error_ratio
  bins: 40
