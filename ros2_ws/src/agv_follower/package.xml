<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>agv_follower</name>
  <version>0.1.0</version>
  <description>The line-follower shell every controller shares: perception (line and sonar freshness, loss timers), the supervisor (fuzzy situation memberships, crisp emergency stop and its recovery), one speed and braking law, and the cmd_vel node; controllers plug in a steering law.</description>
  <maintainer email="agv-stack@example.org">AGV stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>agv_common</exec_depend>
  <exec_depend>agv_description</exec_depend>
  <exec_depend>agv_sonar</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- numba (the sonar arcs kernel, perception.py): pip, as for agv_fuzzy -->
  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
