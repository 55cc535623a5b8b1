<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>glider_ros</name>
  <version>0.1.0</version>
  <description>
    ROS 2 plumbing shared by the glider nodes: QoS profiles, parameter declaration that
    survives bad values and malformed parameter files, bad-input accounting, and the
    node entry point. No simulator code: the onboard nodes depend on it.
  </description>
  <maintainer email="maintainers@glider-ros.org">Glider ROS maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>glider_msgs</exec_depend>
  <exec_depend>glider_dynamics</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
