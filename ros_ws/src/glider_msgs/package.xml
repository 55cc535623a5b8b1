<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>glider_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages and services of the underwater glider node graph (Leonard and Graver 2001
    longitudinal-plane model): sensor readings, the full glider state, actuator commands
    and the commanded glide path. SI units; inertial frame x horizontal, z positive down;
    body frame x forward along the long axis, z down, pitch theta positive nose-up.
  </description>
  <maintainer email="maintainers@glider-ros.org">Glider ROS maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
