<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wbt_ros</name>
  <version>0.2.0</version>
  <description>Live rider well-being/trust belief and yield/unyield decision support for a
    self-driving scooter: a Bayesian filter over two dynamic Bayesian networks (IJCAI-25) as a ROS 2 node.</description>
  <maintainer email="dev@wbt.invalid">wbt_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- This folder is the ROS package; the Python code is the repository's (wbt_ros/,
       msg_adapters/, params/, tests/ are symlinks to the root's folders, setup.py to its setup.py). -->

  <!-- The node and the bag tools (runtime). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <!-- The typed interaction/recommendation/belief messages (interfaces/wbt_msgs in this repo). -->
  <exec_depend>wbt_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- launch/wbt.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- `wbt record` / `wbt replay` (pip: mcap, mcap-ros2-support; no rosdep keys in Jazzy). -->
  <!-- Offline fitting and evaluation (`wbt fit`, `wbt evaluate`) need pgmpy and pandas from pip:
       pip install "wbt_ros[fit]"; the node never imports them. -->

  <!-- `colcon test` runs tests/ with these; the tests of what has no rosdep key (mcap, rosbags,
       pgmpy and the fitting stack: pip extras bags, interop, fit) skip with the reason. -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>ros2cli</test_depend>
  <test_depend>ros2launch</test_depend>
  <test_depend>ros2param</test_depend>
  <test_depend>ros2service</test_depend>
  <test_depend>ros2topic</test_depend>
  <test_depend>ros2lifecycle</test_depend>
  <test_depend>ros2interface</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
