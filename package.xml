<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>piston_vib_ros</name>
  <version>0.1.0</version>
  <description>Piston primary (reciprocating) and secondary (lateral) dynamics with an oil-film damper, for engine test benches: rclpy nodes, a numpy/scipy core solver (numba-compiled hot loops), MCAP recording and replay.</description>
  <maintainer email="piston-vib@example.com">piston_vib developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-mcap-ros2-support</exec_depend>
  <!-- imported only by piston-vib export, replay of an MDF4 measurement file, piston-vib fmu -->
  <exec_depend>python3-asammdf</exec_depend>
  <exec_depend>python3-pythonfmu</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <!-- piston-vib sweep: progress bar, and the Dask engine (imported only when a sweep runs on Dask) -->
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <!-- imported only by piston-vib report -->
  <exec_depend>python3-plotly</exec_depend>
  <!-- piston-vib sweep, sample kind saltelli only: its sampler and Sobol indices (a pip package: python3-salib) -->
  <exec_depend>python3-salib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-rosbags</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <!-- test/ros/export/test_fmu.py: the FMU's modelDescription.xml against the FMI 2.0 schema -->
  <test_depend>python3-lxml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
