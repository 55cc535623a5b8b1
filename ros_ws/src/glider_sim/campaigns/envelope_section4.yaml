# Robustness envelope of section IV's LQR (the paper's, no integral action; the observer's
# estimate fed back, as the demo flies it): ROGUE from the 45 deg dive to the 30 deg dive,
# the true vehicle's K_L, K_D, K_M and added masses each scaled by U(1 - delta, 1 + delta)
# of the vehicle file that the observer and the controller assume.
#   python -m glider_sim campaign <this file> --out runs/envelope-section4
campaign: 1
name: section IV LQR
mission: section4
runs: 40
seed: 11
duration: 120.0
grid:
  delta: [0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5]
draw:
  simulator:mismatch.K_L: {uniform: [1 - delta, 1 + delta]}
  simulator:mismatch.K_D: {uniform: [1 - delta, 1 + delta]}
  simulator:mismatch.K_M: {uniform: [1 - delta, 1 + delta]}
  simulator:mismatch.added_mass: {uniform: [1 - delta, 1 + delta]}
success:
  glide_within: 1.0       # [deg] of the 30 deg dive from t = 90 s to the end
  speed_within: 0.01      # [m/s] of 0.3 m/s
  by: 90.0
metrics: [glide_angle_deg, speed, glide_error_deg, speed_error, steady_glide_error_deg,
          steady_speed_error, settle_time_s, max_pump_rate, stop_rp1, stop_mb,
          estimate_glide_error_deg, t_end, lost, observer_resets]
plot:
  kind: envelope
  x: delta
  metrics: [steady_glide_error_deg]
  label: section IV LQR (no integral action)
  xlabel: 'delta: K_L, K_D, K_M and the added masses each scaled by U(1 - delta, 1 + delta)'
