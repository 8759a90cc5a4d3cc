<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>robust_planner</name>
  <version>0.1.0</version>
  <description>Robust minimum-effort point-to-point motion planning for flexible mechatronic systems
    (Pontryagin's principle with sensitivity end conditions and smooth actuator saturation).</description>
  <maintainer email="robust-planner@example.com">robust_planner developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every import of robust_planner/ and launch/ is declared here (test/unit/test_packaging.py checks). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-sympy</exec_depend>
  <exec_depend>python3-symengine</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>unique_identifier_msgs</exec_depend>
  <!-- the typed service and action (robust_planner_interfaces/ beside this package); the nodes run without it -->
  <exec_depend>robust_planner_interfaces</exec_depend>
  <!-- CasADi + IPOPT (worst-case plans), from PyPI: pip install casadi (pinned in requirements.txt) -->
  <exec_depend>python3-casadi-pip</exec_depend>
  <!-- Ray (motion libraries on a cluster, the address option of robust-planner library), from PyPI: pip install ray -->
  <exec_depend>python3-ray-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
