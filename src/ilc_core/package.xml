<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ilc_core</name>
  <version>0.1.0</version>
  <description>The ROS-free engine of iterative learning control: trial data, systems, filters, update laws, convergence certificates, lifted operators, plant models, trajectories, feedback laws and the numpy simulation; the scenario layer (parameter files to objects), trial bags with rosbags, and the offline ilc command. No rclpy.</description>
  <maintainer email="dev@ilc.local">ILC developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ilc_formats</exec_depend>
  <!-- ilc_msgs: only its .msg definitions, read as text by the trial-bag schema (no generated code is imported) -->
  <exec_depend>ilc_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rosbags (rosbag2 bags without rosbag2) has no rosdep key: pip install rosbags==0.11.9 -->
  <!-- mcap (the CRC check of a rosbag2-written MCAP) neither: pip install mcap==1.6.0 -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
