<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gdls_ik</name>
  <version>0.1.0</version>
  <description>
    Singularity-robust velocity inverse kinematics: damped least squares with a Gaussian damping
    factor per singular value (G-DLS), tuned offline by a genetic algorithm, with the classic
    DLS family for comparison, a simulated arm, MCAP recording and review.
  </description>
  <maintainer email="maintainers@gdls-ik.invalid">gdls_ik maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- the kernel gdls_ik.native._kernel (C++17, required): Python.h, pybind11 and Eigen's headers (a C++ compiler comes with ROS) -->
  <build_depend>python3-dev</build_depend>
  <build_depend>pybind11-dev</build_depend>
  <build_depend>eigen</build_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <!-- pygad, mcap, mcap-ros2-support and foxglove-sdk have no rosdep key yet: `pip install -r requirements.txt`. -->
  <exec_depend>pinocchio</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
