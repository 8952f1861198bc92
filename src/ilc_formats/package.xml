<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ilc_formats</name>
  <version>0.1.0</version>
  <description>ROS 2 data formats in plain Python, no rclpy: sensor_msgs/JointState as serialized CDR, time stamps, ROS 2 parameter files and parameter tables. Shared by the ROS-free core and every node.</description>
  <maintainer email="dev@ilc.local">ILC developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
