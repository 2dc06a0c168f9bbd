"""ROS 2 nodes of nabi_hw: thin wrappers that own a driver's loop and convert messages."""
