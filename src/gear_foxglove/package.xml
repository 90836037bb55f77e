<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gear_foxglove</name>
  <version>0.1.0</version>
  <description>Foxglove WebSocket bridge (foxglove-sdk) serving the gear rig monitor's topics and /diagnostics with their ros2msg schemas.</description>
  <maintainer email="rig-monitor@example.com">Gear rig monitor team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>gear_msgs</exec_depend>
  <exec_depend>gear_msgs_py</exec_depend>
  <exec_depend>gear_runtime</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
