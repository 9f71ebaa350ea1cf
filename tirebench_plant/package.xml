<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tirebench_plant</name>
  <version>0.1.0</version>
  <description>The tire-roller bench model (friction models, motor, roller), the simulated plant node and the hardware driver.</description>
  <maintainer email="tirebench@example.com">tirebench developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tirebench_msgs</exec_depend>
  <!-- plant_node and driver_node also run on tirebench_node (the node layer), which is not
       declared here: tirebench_node depends on this package's parameter library, and colcon
       refuses a dependency cycle.  The libraries of this package never import it. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
