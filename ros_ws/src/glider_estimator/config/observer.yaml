# Observer parameters for the section IV experiment (estimate feedback in lockstep).
# Use: ros2 run glider_estimator observer --ros-args --params-file <this file>
/**/observer:
  ros__parameters:
    use_sim_time: true
    vehicle_file: ""              # the vehicle the observer assumes (empty: ROGUE)
    glide_path:                   # linearize about this path until control/glide_path says
      angle: -30.0                # [deg]
      speed: 0.3                  # [m/s]
      rp3: .nan                   # [m] NaN: nominal
    input_noise: [0.001, 0.001, 1.0e-5]   # std of applied minus commanded u
    noise_period: 0.1             # [s] hold period of those errors
    # extra process noise per state (x, z, theta, omega2, v1, v3, rp1, rp3, pp1, pp3, mb)
    # [SI/sqrt(s)] for model uncertainty; none here (the estimate feeds the controller)
    state_noise: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    initial:
      x: 0.0                      # [m] e.g. the last GPS fix
      x_std: 1.0                  # [m]
    lockstep:
      wait_for_commands: true     # true with the simulator's estimate-feedback lockstep
      wait_timeout: 2.0           # [s wall]
