# The transforms of a tf2 frame tree (the /tf and /tf_static topics): the upstream ROS 2
# definition (ros2/geometry2, tf2_msgs), field for field, so that the type name and its hash
# are upstream's and rviz, Foxglove and bag readers take these messages as tf2's own.
geometry_msgs/TransformStamped[] transforms
