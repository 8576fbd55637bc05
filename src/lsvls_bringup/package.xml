<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>lsvls_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the whole LSVLS graph, rosbag2 recording and replay, offline evaluation and the report against the paper; installs params/.</description>
  <maintainer email="maintainers@lsvls.invalid">LSVLS maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>lsvls_core</exec_depend>
  <exec_depend>lsvls_ros</exec_depend>
  <exec_depend>wiimote_driver</exec_depend>
  <exec_depend>triangulation</exec_depend>
  <exec_depend>ekf_tracker</exec_depend>
  <exec_depend>camera_scheduler</exec_depend>
  <exec_depend>winder_controller</exec_depend>
  <exec_depend>rig_calibration</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
