<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>glider_bringup</name>
  <version>0.1.0</version>
  <description>
    Bring-up of the glider node graph: the launcher (start several nodes like ros2 run, stop
    them cleanly), composition (any set of the nodes in one process on one executor), the
    demo (the paper's section IV experiment and the sawtooth mission) and the plots of a bag.
  </description>
  <maintainer email="maintainers@glider-ros.org">Glider ROS maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>glider_dynamics</exec_depend>
  <exec_depend>glider_ros</exec_depend>
  <exec_depend>glider_sim</exec_depend>
  <exec_depend>glider_estimator</exec_depend>
  <exec_depend>glider_control</exec_depend>
  <exec_depend>glider_bag</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
