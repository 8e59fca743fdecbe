<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>radloc_bridge</name>
  <version>0.1.0</version>
  <description>Bridge between a robot (odometry, count rate, cmd_vel) and radloc online (active localization of radiation sources)</description>
  <maintainer email="maintainers@radloc.invalid">radloc maintainers</maintainer>
  <license>MIT OR Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
