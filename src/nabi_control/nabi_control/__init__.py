"""NABi-2 gait control: the trampoline state machine over a virtual robot, balance, pronking,
directional pronking and walking controllers, and the gait controller node."""
