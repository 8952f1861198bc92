<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ilc_bringup</name>
  <version>0.1.0</version>
  <description>Bringing up a learning run: the simulator and the controller composed in one process (as a controller manager hosts controllers next to the hardware), the launch files, and `ilc run`, the whole learning run over ROS in one command.</description>
  <maintainer email="dev@ilc.local">ILC developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sim_bridge</exec_depend>
  <exec_depend>ilc_controller</exec_depend>
  <exec_depend>ilc_learner</exec_depend>
  <exec_depend>ilc_core</exec_depend>
  <exec_depend>ilc_formats</exec_depend>
  <exec_depend>ilc_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the launch files: a full ROS 2 install has them (not on PyPI) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
