# Mission node parameters. Use: ros2 run glider_control mission --ros-args --params-file
# <this file> -p plan_file:=<plan.yaml>; or give the plan here as plan.* parameters.
/**/mission:
  ros__parameters:
    use_sim_time: true
    vehicle_file: ""
    plan_file: ""          # empty: the plan below
    plan:
      dive_angle: -30.0
      climb_angle: 30.0
      speed: 0.3
      rp3: .nan
      top_depth: 2.0
      bottom_depth: 30.0
      yos: 3
      surface: true
      surface_depth: 0.3
