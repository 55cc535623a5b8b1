# Simulator parameters for the paper's section IV experiment (Leonard and Graver 2001):
# ROGUE on the steady 45 deg dive of Table II (the ballast of the 30 deg, 0.30 m/s glide),
# flown in lockstep for 120 s of simulated time.
# Use: ros2 run glider_sim simulator --ros-args --params-file <this file>
/**/simulator:
  ros__parameters:
    use_sim_time: true
    vehicle_file: ""              # empty: ROGUE, shipped with glider_dynamics
    pacing: lockstep              # lockstep | realtime
    realtime_factor: 1.0          # realtime pacing only
    realtime:
      wait_for_graph: false       # realtime pacing: start once the graph is ready
    step: 0.1                     # [s] command hold and sensor sampling grid
    substep: 0.02                 # [s] largest RK4 step
    duration: 120.0               # [s] simulated time; 0 runs until stopped
    seed: 1
    initial:
      glide_angle: -45.0          # [deg]
      speed: .nan                 # [m/s] NaN: the ballast sets the speed
      ballast: 1.3541             # [kg] m_b of the 30 deg, 0.30 m/s glide (Table II: 1.36)
      rp3: .nan                   # [m] NaN: the vehicle's nominal 0.04 m
    sensors:                      # rate [Hz] (0: off), noise standard deviation [SI]
      pitch: {rate: 10.0, noise: [0.0017453292519943296]}     # 0.1 deg
      moving_mass: {rate: 10.0, noise: [0.0005, 0.0005]}     # 0.5 mm
      ballast: {rate: 10.0, noise: [0.001]}                  # 1 g
      depth: {rate: 10.0, noise: [0.01]}                     # 1 cm
    actuator:
      bias: [0.0, 0.0, 0.0]       # applied minus commanded (u1 [N], u3 [N], u4 [kg/s])
      noise: [0.001, 0.001, 1.0e-5]
    disturbance:
      current: [0.0, 0.0]         # [m/s] water current (horizontal, vertical)
    mismatch:                     # true / assumed: scales the true vehicle's coefficients
      K_D: 1.0
      K_L: 1.0
      K_M: 1.0
      added_mass: 1.0
    lockstep:
      feedback: estimate          # estimate | truth: what the controller answers
      ready_topics: [estimate/state]
      stall_timeout: 5.0          # [s wall] without an answer before a stall is reported
      clock_again: 0.5            # [s wall] a step waits before its /clock is sent again
      stall_action: wait          # wait | hold | shutdown
