<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gear_twin</name>
  <version>0.1.0</version>
  <description>Digital twin of a spur-gear pair (3-DOF lumped model with backlash and bearing clearances) that watches for nonlinear and chaotic motion: simulator, Lyapunov/regime monitor, sweeps.</description>
  <maintainer email="gear-twin@users.noreply.github.com">gear_twin developers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the code imports: the nodes (rclpy and the message/service packages), the
       ament index (io.bag, twin.launch.py), the launch files (ros2launch for `ros2 launch`,
       launch, launch_ros). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rosdep's python.yaml: python3-numba maps to the distribution's package on every Debian
       and Ubuntu release (noble included); the pinned numba of requirements.txt comes from PyPI
       all the same. -->
  <exec_depend>python3-numba</exec_depend>
  <!-- No rosdep key, so no exec_depend (an unknown key makes `rosdep install` fail):
       zstandard (the MCAP writer's zstd chunk compression; Debian and Ubuntu package it as
       python3-zstandard), mcap, rerun-sdk, dask and distributed. mcap-ros2-support and rosbags
       have pip-only keys (mcap-ros2-support, python3-rosbags-pip), left out for the same pinned
       install. All of them: `pip install -r requirements.txt` beside `rosdep install`. The key
       rosdep lacks, as it would go into rosdistro's rosdep/python.yaml:
         python3-zstandard:
           debian: [python3-zstandard]
           ubuntu: [python3-zstandard] -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
