<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>glider_bag</name>
  <version>0.1.0</version>
  <description>
    MCAP recording and replay of the glider topics: a recorder node that writes serialized
    messages as rosbag2 does (profile ros2, ros2msg schemas, cdr, offered QoS), and a replay
    CLI/node that republishes a bag with its original timing, and a live view node that
    serves the topics and a 3-D scene to Foxglove over its WebSocket protocol (foxglove-sdk).
  </description>
  <maintainer email="maintainers@glider-ros.org">Glider ROS maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>glider_ros</exec_depend>
  <exec_depend>glider_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>glider_msgs</exec_depend>
  <exec_depend>glider_dynamics</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-dbdreader-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-websockets</exec_depend>
  <exec_depend>python3-protobuf</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
