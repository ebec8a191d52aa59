<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>agv_view</name>
  <version>0.1.0</version>
  <description>A live view of the stack in Foxglove: the scene, the camera with the tracker's windows, frame transforms and plots, served over the Foxglove WebSocket protocol, live or from a replayed bag.</description>
  <maintainer email="agv-stack@example.org">AGV stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>agv_common</exec_depend>
  <exec_depend>agv_description</exec_depend>
  <exec_depend>agv_eval</exec_depend>
  <exec_depend>agv_follower</exec_depend>
  <exec_depend>agv_sim</exec_depend>
  <exec_depend>agv_sonar</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-websockets</test_depend>
  <test_depend>python3-protobuf</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
