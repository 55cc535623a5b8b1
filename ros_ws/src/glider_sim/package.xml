<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>glider_sim</name>
  <version>0.1.0</version>
  <description>Simulator of the Leonard and Graver (2001) underwater glider: integrates the glider_dynamics model and publishes ground truth and noisy sensor readings.</description>
  <maintainer email="maintainers@glider-ros.org">Glider ROS maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>glider_msgs</exec_depend>
  <exec_depend>glider_dynamics</exec_depend>
  <exec_depend>glider_ros</exec_depend>
  <!-- fast time (python -m glider_sim fly): the onboard cores, and glider_bag for bags -->
  <exec_depend>glider_estimator</exec_depend>
  <exec_depend>glider_control</exec_depend>
  <exec_depend>glider_bag</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- campaigns (python -m glider_sim campaign): Dask, Parquet, the progress bar, scipy -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
