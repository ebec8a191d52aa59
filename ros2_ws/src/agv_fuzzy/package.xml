<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>agv_fuzzy</name>
  <version>0.1.0</version>
  <description>Fuzzy steering and speed controller with a supervising expert system.</description>
  <maintainer email="agv-stack@example.org">AGV stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>agv_common</exec_depend>
  <exec_depend>agv_follower</exec_depend>
  <exec_depend>agv_description</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- scikit-fuzzy: pip only (no rosdep key); in the workspace venv -->

  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-scikit-fuzzy-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>agv_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
