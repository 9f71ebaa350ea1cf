<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tirebench_trajectory</name>
  <version>0.1.0</version>
  <description>Reference trajectories for the bench by model inversion, with a feasibility check, and the trajectory node.</description>
  <maintainer email="tirebench@example.com">tirebench developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tirebench_msgs</exec_depend>
  <exec_depend>tirebench_model</exec_depend>
  <exec_depend>tirebench_plant</exec_depend>
  <exec_depend>tirebench_node</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
