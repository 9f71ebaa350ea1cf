<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tirebench_hardware</name>
  <version>0.1.0</version>
  <description>The real bench's driver library without ROS: serial protocol (COBS, CRC-16), link, driver core, sample plausibility, the device firmware model.</description>
  <maintainer email="tirebench@example.com">tirebench developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>tirebench_model</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-crcmod</exec_depend>
  <exec_depend>python3-cobs</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
