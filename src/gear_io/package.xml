<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gear_io</name>
  <version>0.1.0</version>
  <description>ROS-free encoder data I/O: recordings read and written (rosbag2, mcap, DAQ files) and the counter device frame format with its emulator.</description>
  <maintainer email="rig-monitor@example.com">Gear rig monitor team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>gear_msgs_py</exec_depend>
  <exec_depend>gear_rig</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
