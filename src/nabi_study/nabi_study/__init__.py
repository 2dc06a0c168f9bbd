"""nabi_study: offline studies of the dissertation, ROS-free (see README.md)."""
