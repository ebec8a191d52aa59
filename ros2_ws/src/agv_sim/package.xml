<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>agv_sim</name>
  <version>0.1.0</version>
  <description>Simulator standing in for the golf cart: vehicle dynamics, a simulated Galil controller with its PID, the world (line, terrain, obstacles).</description>
  <maintainer email="agv-stack@example.org">AGV stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>agv_common</exec_depend>
  <exec_depend>agv_description</exec_depend>
  <exec_depend>agv_motion</exec_depend>
  <exec_depend>agv_sonar</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- numba (camera coverage and noise kernels): pip, as for agv_fuzzy -->
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>agv_vision</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
