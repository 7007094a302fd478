<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tasched_ros</name>
  <version>0.1.0</version>
  <description>
    Multilevel scheduling of a worldwide array of survey telescopes on ROS 2: a global scheduler
    assigns sky fields to sites, per-site schedulers turn the plan into telescope queues, and
    telescope drivers execute them and report results back.
  </description>
  <maintainer email="tasched-maintainers@example.org">tasched_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <!-- Runtime: ROS 2 packages, then Python libraries by rosdep key (keys of pip-only libraries
       are named as rosdep's python3-<name> convention; test/test_dependencies.py checks this list
       against the imports, and requirements.txt pins the same libraries for the venv). -->
  <exec_depend>tasched_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-astropy</exec_depend>
  <exec_depend>python3-astropy-iers-data</exec_depend>
  <exec_depend>python3-astropy-healpix</exec_depend>
  <exec_depend>python3-pyerfa</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pulp</exec_depend>
  <exec_depend>python3-highspy</exec_depend>
  <exec_depend>python3-ortools</exec_depend>
  <exec_depend>python3-astroplan</exec_depend>
  <!-- the driver conformance kit is also a pytest plugin (tasched_ros.conformance) -->
  <exec_depend>python3-pytest</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rich</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <exec_depend>python3-mcap</exec_depend>

  <!-- Tests: pytest, hypothesis for the fuzzing of the services, catkin_pkg to parse
       package.xml, and the style/architecture gates run as commands. -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>action_msgs</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <test_depend>python3-mcap-ros2-support</test_depend>
  <test_depend>ruff</test_depend>
  <test_depend>python3-import-linter</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
