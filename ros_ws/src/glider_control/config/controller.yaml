# Controller parameters for the section IV experiment: LQR for the 30 deg dive, switched
# on at t = 5 s. Use: ros2 run glider_control controller --ros-args --params-file <this file>
/**/controller:
  ros__parameters:
    use_sim_time: true
    vehicle_file: ""              # the vehicle the controller assumes (empty: ROGUE)
    period: 0.1                   # [s] control period of the discrete LQR design
    enable_time: 5.0              # [s] commands are zero before
    feedback: estimate            # estimate | truth
    glide_path:
      angle: -30.0                # [deg]
      speed: 0.3                  # [m/s]
      rp3: .nan                   # [m] NaN: nominal
    lqr:                          # the paper's weights (section IV)
      Q: [0.05, 0.5, 1.0, 2.0, 2.0, 0.1, 0.1, 1.0, 1.0, 0.5]
      R: [1.0, 1.0, 1.0]
      integral: [0.0, 0.0]        # weights of int(V - V_d), int(rp3 - rp3_d); 0: none (paper)
    transition:                   # glide changes the LQR alone cannot fly (sawtooth turns)
      feedforward: true           # ballast and moving mass driven to the new glide first
      threshold: 15.0             # [deg] a larger change (or dive <-> climb) is a transition
      rate_fraction: 0.8          # of the pump limit
      blend: 10.0                 # [s] from feedforward to LQR
