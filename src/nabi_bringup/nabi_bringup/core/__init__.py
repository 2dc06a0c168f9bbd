"""Algorithm cores of nabi_bringup: plain Python (numpy, pinocchio, mujoco), no ROS imports."""
