<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>collidability_ros</name>
  <version>0.1.0</version>
  <description>
    Real-time obstacle avoidance for redundant arms with the collidability measure of Choi and
    Kim: velocity-bounded kinematic and torque-bounded dynamic redundancy resolution, an obstacle
    tracker, a Pinocchio plant, and MCAP recording.
  </description>
  <maintainer email="maintainers@collidability-ros.invalid">collidability_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- Compiled kernels of the measures (core/_kernels.py); pip: numba, see constraints.txt. -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Pinocchio (pip `pin`), mcap and rosbags come from PyPI: see requirements.txt. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
