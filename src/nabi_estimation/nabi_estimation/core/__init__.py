"""Algorithm cores of nabi_estimation: plain Python (numpy, pinocchio, mujoco), no ROS imports."""
