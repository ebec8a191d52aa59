<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>agv_eval</name>
  <version>0.1.0</version>
  <description>Courses, closed-loop runs of the whole graph, metrics and comparison reports.</description>
  <maintainer email="agv-stack@example.org">AGV stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>agv_common</exec_depend>
  <exec_depend>agv_description</exec_depend>
  <exec_depend>agv_sim</exec_depend>
  <exec_depend>agv_motion</exec_depend>
  <exec_depend>agv_vision</exec_depend>
  <exec_depend>agv_sonar</exec_depend>
  <exec_depend>agv_fuzzy</exec_depend>
  <exec_depend>agv_bag</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- ray (sweeps, agv_eval.sweep) and cma (scripts/tune, agv_eval.tune): pip only (no rosdep
       key); in the workspace venv -->

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-ray-pip</exec_depend>
  <exec_depend>python3-cma-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
