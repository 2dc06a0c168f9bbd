"""Small ROS tools around the simulator (test and benchmark peers)."""
