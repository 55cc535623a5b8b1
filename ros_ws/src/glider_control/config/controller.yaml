# Parameters of the controller node (placeholder: the node declares no parameters of its own
# yet). Use with: ros2 run glider_control controller --ros-args --params-file <this file>
/**:
  ros__parameters:
    use_sim_time: false
