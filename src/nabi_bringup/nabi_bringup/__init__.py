"""NABi-2 bringup: Python start scripts for the simulated and the real robot graph, YAML configuration,
teleop, MCAP recording and analysis tools."""
