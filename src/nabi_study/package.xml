<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nabi_study</name>
  <version>0.1.0</version>
  <description>Offline studies of the dissertation, ROS-free: the chapter 6 jumping-energetics Monte Carlo (three-link monoped, SLIP-Raibert against trajectory optimisation, CasADi/IPOPT, Dask).</description>
  <maintainer email="maintainers@nabi-stack.org">NABi-2 stack maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>pinocchio</test_depend>
  <test_depend>nabi_testing</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
