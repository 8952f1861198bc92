<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ilc_ros</name>
  <version>0.1.0</version>
  <description>What every node of the workspace shares over ROS: the QoS profile of each topic, the serialized joint-state encoders, rclpy message classes for the core's packing, the one node skeleton (executor, signals, clean shutdown) and the one parameter mechanism (a parameter table declared with descriptors and validated).</description>
  <maintainer email="dev@ilc.local">ILC developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ilc_msgs</exec_depend>
  <exec_depend>ilc_formats</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
