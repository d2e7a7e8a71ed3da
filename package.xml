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
  <!-- zstd chunk compression of the MCAP writer (imported by mcap). -->
  <exec_depend>python3-zstandard</exec_depend>
  <!-- Not in rosdep's base keys: numba, mcap, mcap-ros2-support, rosbags, rerun-sdk and dask come from
       PyPI (requirements.txt). -->
  <exec_depend>python3-numba</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
