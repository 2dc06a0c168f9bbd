"""NABi-2 MuJoCo simulation: the physics and actuator core and the node that stands in for the hardware managers."""
