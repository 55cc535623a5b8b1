# Region of attraction of the paper's LQR (section IV: the paper's Q and R, no integral
# action): from steady glides on a grid of initial glide angles and speeds to the 30 deg
# dive and to the 30 deg climb (0.3 m/s), with ROGUE's actuator limits, with the pump rate
# unbounded (10 kg/s, 200 times ROGUE's 0.05 kg/s), and with every limit but the empty
# tank lifted; on the true state (the paper's full-state loop) and on the observer's
# estimate (the flown graph). Glide angles of no steady glide (|xi| < 20 deg for ROGUE) are
# rows that could not be flown (grey).
#   python -m glider_sim campaign <this file> --out runs/roa
campaign: 1
name: region-of-attraction
mission: glide_step
runs: 1
seed: 1
duration: 200.0
parameters:
  # The LQR from t = 0, so that the initial glide is the initial condition. (Section IV's
  # 5 s with zero commands lets the actuator noise tip the open-loop 30 deg climb over.)
  controller:enable_time: 0.0
grid:
  initial_angle:
    linspace: [-70.0, 70.0, 15]
    sets: [simulator:initial.glide_angle]
  initial_speed:
    values: [0.2, 0.3, 0.4]
    sets: [simulator:initial.speed]
  target:
    values: [-30.0, 30.0]
    sets: [controller:glide_path.angle, observer:glide_path.angle]
  feedback:
    values: [truth, estimate]
    sets: [simulator:lockstep.feedback, controller:feedback]
  limits:
    cases:
      ROGUE: {}
      pump 10 kg/s:
        vehicle:actuators.u4_max: 10.0
      all lifted:
        vehicle:actuators.u4_max: 10.0
        vehicle:actuators.mb_max: 100.0
        vehicle:actuators.rp1_min: -10.0
        vehicle:actuators.rp1_max: 10.0
        vehicle:actuators.rp3_min: -10.0
        vehicle:actuators.rp3_max: 10.0
        vehicle:actuators.u1_max: 1000.0
        vehicle:actuators.u3_max: 1000.0
success:
  glide_within: 1.0       # [deg] of the target, from t = 150 s to the end
  speed_within: 0.01      # [m/s]
  by: 150.0
  no_actuator_stops: false  # a stop hit on the way is allowed: convergence is judged
metrics: [glide_angle_deg, speed, glide_error_deg, speed_error, settle_time_s,
          pitch_range_deg, max_pump_rate, stop_rp1, stop_mb, t_end, lost, observer_resets]
plot:
  kind: region
  x: initial_angle
  y: initial_speed
  panels: [target, feedback, limits]
  xlabel: initial glide angle [deg]
  ylabel: initial speed [m/s]
