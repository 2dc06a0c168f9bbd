"""The study's cores: plain Python, numpy and CasADi, no ROS."""
