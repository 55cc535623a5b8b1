# Robustness envelope of the sawtooth (3 yos between 2 m and 30 m at +-30 deg, 0.3 m/s,
# then up to the surface) with its onboard settings: the extended observer with state
# noise on v1 and v3 and the LQR with integral action on the speed and r_p3 errors
# (glider_control's sawtooth.yaml), feedback turns between dive and climb. The true
# vehicle's K_L, K_D, K_M and added masses each scaled by U(1 - delta, 1 + delta).
#   python -m glider_sim campaign <this file> --out runs/envelope-sawtooth
campaign: 1
name: sawtooth with integral action
mission: sawtooth
runs: 8
seed: 12
grid:
  delta: [0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5]
draw:
  simulator:mismatch.K_L: {uniform: [1 - delta, 1 + delta]}
  simulator:mismatch.K_D: {uniform: [1 - delta, 1 + delta]}
  simulator:mismatch.K_M: {uniform: [1 - delta, 1 + delta]}
  simulator:mismatch.added_mass: {uniform: [1 - delta, 1 + delta]}
success:
  glide_within: 1.0       # [deg]: the mean glide of each dive's and climb's last 20 s
  speed_within: 0.01      # [m/s]
  window: 20.0
  mission_done: true      # and back at the surface
metrics: [glide_angle_deg, speed, leg_glide_error_deg, leg_speed_error, yos_done, done,
          max_pump_rate, stop_rp1, stop_mb, estimate_glide_error_deg, t_end, lost,
          observer_resets]
plot:
  kind: envelope
  x: delta
  metrics: [leg_glide_error_deg]
  label: sawtooth, integral action
  xlabel: 'delta: K_L, K_D, K_M and the added masses each scaled by U(1 - delta, 1 + delta)'
