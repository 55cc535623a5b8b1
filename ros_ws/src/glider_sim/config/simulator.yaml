# Parameters of the simulator node (placeholder: the node declares no parameters of its own
# yet). Use with: ros2 run glider_sim simulator --ros-args --params-file <this file>
/**:
  ros__parameters:
    use_sim_time: false
