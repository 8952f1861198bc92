<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ilc_controller</name>
  <version>0.1.0</version>
  <description>Joint-space PD controller (optional gravity compensation) that adds a learned feedforward to its effort or position reference, and the trial runner that resets, plays and records each trial as a rosbag2 bag.</description>
  <maintainer email="dev@ilc.local">ILC developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ilc_msgs</exec_depend>
  <exec_depend>ilc_core</exec_depend>
  <exec_depend>ilc_formats</exec_depend>
  <exec_depend>ilc_ros</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
