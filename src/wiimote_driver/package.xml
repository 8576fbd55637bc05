<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wiimote_driver</name>
  <version>0.1.0</version>
  <description>Nintendo Wiimote IR camera driver node: publishes IR blob pixels, CameraInfo and diagnostics; sim and HID (Bluetooth) backends.</description>
  <maintainer email="maintainers@lsvls.invalid">LSVLS maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>lsvls_core</exec_depend>
  <exec_depend>lsvls_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
