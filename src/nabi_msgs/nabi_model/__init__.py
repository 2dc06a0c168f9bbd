"""The NABi-2 robot model and the names every package agrees on. Plain Python, no ROS.

`nabi_model.names` holds joint, leg and foot names; `nabi_model.model` finds the one robot MJCF
(``nabi2.xml``, with ``scene.xml`` that puts it on a floor; installed to ``share/nabi_msgs/model``)
and loads the scene into MuJoCo and the robot into pinocchio;
`nabi_model.errors` holds the project's base exception types.
"""
