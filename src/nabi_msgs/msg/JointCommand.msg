# A command for a set of joints in the modes of the BEAR actuator, one entry per joint.
# All arrays have the length of `name` (joint names as in robot.md; a subset is allowed).
# Receivers reject the whole message if any array has another length, a name is unknown or
# duplicated, a mode is unknown, or any value it uses is NaN or infinite.
#
# What the actuator does in each mode (evaluated on the actuator at its kHz loop rate):
#   MODE_TORQUE    tau = effort_nm                                     (BEAR mode 0, goal_iq = tau / K_T)
#   MODE_VELOCITY  velocity loop to velocity_rad_s                      (BEAR mode 1)
#   MODE_POSITION  position cascade to position_rad                     (BEAR mode 2)
#   MODE_IMPEDANCE tau = kp (position_rad - q) + kd (velocity_rad_s - qd) + effort_nm
#                                                                       (BEAR mode 3, direct force)
#   MODE_DAMPING   passive damping, the e-stop state (torque_enable = 3); other fields unused
uint8 MODE_TORQUE=0
uint8 MODE_VELOCITY=1
uint8 MODE_POSITION=2
uint8 MODE_IMPEDANCE=3
uint8 MODE_DAMPING=4

std_msgs/Header header      # stamp: when the command was computed (ROS or sim time)
string[] name               # joint names
uint8[] mode                # one of MODE_*
float64[] position_rad      # goal position [rad] (POSITION, IMPEDANCE)
float64[] velocity_rad_s    # goal velocity [rad/s] (VELOCITY, IMPEDANCE)
float64[] effort_nm         # torque [N m] (TORQUE) or feed-forward torque [N m] (IMPEDANCE)
float64[] kp_nm_per_rad     # stiffness [N m/rad] (IMPEDANCE), >= 0
float64[] kd_nm_s_per_rad   # damping [N m s/rad] (IMPEDANCE), >= 0
