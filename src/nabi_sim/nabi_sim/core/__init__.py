"""Algorithm cores of nabi_sim: plain Python (numpy, pinocchio, mujoco), no ROS imports."""
