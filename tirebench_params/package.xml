<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tirebench_params</name>
  <version>0.1.0</version>
  <description>ROS 2 parameter files and value ranges without ROS: the reader of the parameter-file format with rcl's value rules, one-line errors, and the range records every parameter is checked against.</description>
  <maintainer email="tirebench@example.com">tirebench developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
