"""Analysis of recorded bags: reading (bag), metrics (metrics, report) and figures (plots).

Plain Python (numpy, mcap, mcap_ros2, matplotlib); no ROS import, so it runs anywhere a bag is.
"""
