"""Algorithm cores of nabi_control: plain Python (numpy, pinocchio, mujoco), no ROS imports."""
