<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tirebench_bringup</name>
  <version>0.1.0</version>
  <description>The tirebench launcher, MCAP recording in rosbag2 layout, replay, analysis and introspection tools.</description>
  <maintainer email="tirebench@example.com">tirebench developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tirebench_msgs</exec_depend>
  <exec_depend>tirebench_model</exec_depend>
  <exec_depend>tirebench_hardware</exec_depend>
  <exec_depend>tirebench_plant</exec_depend>
  <exec_depend>tirebench_node</exec_depend>
  <exec_depend>tirebench_trajectory</exec_depend>
  <exec_depend>tirebench_control</exec_depend>
  <exec_depend>tirebench_bag</exec_depend>
  <exec_depend>tirebench_identification</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
