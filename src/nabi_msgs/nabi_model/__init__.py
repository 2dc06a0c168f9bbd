"""The NABi-2 robot model and the names every package agrees on. Plain Python, no ROS.

`nabi_model.names` holds joint, leg and foot names; `nabi_model.model` finds the one MJCF file
(installed to ``share/nabi_msgs/model``) and loads it into MuJoCo and pinocchio;
`nabi_model.errors` holds the project's base exception types.
"""
