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
  <!-- Placeholder in the reserved .invalid domain, as the maintainer address, until the
       repository has a public home. -->
  <url type="repository">https://collidability-ros.invalid/collidability_ros.git</url>

  <!-- Every third-party import of the package has a key here, or a pip-only line below
       (test/test_packaging.py checks both lists against the imports). -->

  <!-- ROS (the rclpy runtime; without rclpy the package's own Cyclone DDS runtime is used). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosidl_runtime_py</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>

  <!-- Python libraries with rosdep keys. -->
  <exec_depend>python3-numpy</exec_depend>
  <!-- Pinocchio and coal: released into Jazzy (pip: pin, which brings coal). -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>coal</exec_depend>
  <!-- Compiled kernels of the core (core/*/_kernels.py). -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <!-- rosbags: the Jazzy message definitions and type hashes of the recordings. -->
  <exec_depend>python3-rosbags-pip</exec_depend>

  <!-- pip-only (no rosdep key; install with `pip install -r requirements.txt`, versions in
       constraints.txt):
       pip-only: mcap (MCAP reading and writing; brings zstandard and lz4)
       pip-only: cyclonedds (only without rclpy: the standalone DDS runtime, runtime/dds/)
       pip-only: example-robot-data (named robots panda, ur5, ...: no key, not released into
         Jazzy; the paper's arm needs none)
       pip-only: daqp (the safety filter's QP solver, core/laws/safety.py; MIT)
       pip-only: proxsuite (tests only: an independent QP solver for the safety filter's tests)
       The sweep's NEO peer (optional, bench/requirements.txt; imported only when a sweep runs
       the 'neo' measure):
       pip-only: roboticstoolbox-python
       pip-only: spatialgeometry
       pip-only: spatialmath-python
       pip-only: qpsolvers
       pip-only: dask[distributed] (optional: collidability_sweep scheduler tcp://HOST:PORT)
  -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-packaging</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
