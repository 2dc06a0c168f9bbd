"""Algorithm cores of nabi_hw: plain Python (numpy, pinocchio, mujoco), no ROS imports."""
