# The section IV experiment (120 s: ROGUE from the 45 deg dive, the LQR for the 30 deg
# dive on at 5 s on the observer's estimate) as a Monte Carlo campaign of 1000 runs: the
# true vehicle's K_L, K_D, K_M and added masses each U(0.9, 1.1) of the file, a vertical
# current U(-5, 5) mm/s, each run its own sensor and actuator noise. The benchmark's
# campaign (bench/campaign_speed.py: campaign_runs_per_min, campaign_1000_wall_s).
#   python -m glider_sim campaign <this file> --out runs/section4-mc
campaign: 1
name: section IV Monte Carlo
mission: section4
runs: 1000
seed: 4
draw:
  simulator:mismatch.K_L: {uniform: [0.9, 1.1]}
  simulator:mismatch.K_D: {uniform: [0.9, 1.1]}
  simulator:mismatch.K_M: {uniform: [0.9, 1.1]}
  simulator:mismatch.added_mass: {uniform: [0.9, 1.1]}
  vertical_current:
    uniform: [-0.005, 0.005]
    sets: ['simulator:disturbance.current[1]']
success:
  glide_within: 1.0
  speed_within: 0.01
  by: 90.0
