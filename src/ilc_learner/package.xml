<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ilc_learner</name>
  <version>0.1.0</version>
  <description>The learner node: reads each trial's bag, applies the configured learning law under a convergence certificate and a divergence guard, keeps a crash-safe memory store, and serves the next trial's memory.</description>
  <maintainer email="dev@ilc.local">ILC developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ilc_msgs</exec_depend>
  <exec_depend>ilc_core</exec_depend>
  <exec_depend>ilc_formats</exec_depend>
  <exec_depend>ilc_ros</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
