<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gear_dashboard</name>
  <version>0.1.0</version>
  <description>Live browser dashboard of the gear rig monitor: every rig's state, pinion, depth trend, TSA and moving average, on a local Bokeh server.</description>
  <maintainer email="rig-monitor@example.com">Gear rig monitor team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>gear_msgs</exec_depend>
  <exec_depend>gear_msgs_py</exec_depend>
  <exec_depend>gear_runtime</exec_depend>
  <exec_depend>gear_rig</exec_depend>
  <exec_depend>gear_foxglove</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-bokeh</exec_depend>
  <exec_depend>python3-tornado</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
