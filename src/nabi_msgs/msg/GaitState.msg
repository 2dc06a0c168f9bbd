# The gait state machine's state: enough to draw the phases and events of Fig 3.9.
std_msgs/Header header
string gait                 # active gait: passive, stand, pronk, jump, walk, sit, ...
string phase                # state of the gait's machine, e.g. "flight", "stance", "thrust"
string last_event           # last discrete event, e.g. "liftoff", "touchdown", "nadir"; "" if none
builtin_interfaces/Time last_event_stamp   # when last_event was detected
uint32 event_count          # events detected since the gait was entered
geometry_msgs/Twist cmd_vel # velocity command in use after clamping and staleness checks
                            # (linear.x [m/s], angular.z [rad/s])
bool fault                  # true while in damping because of a fault
string fault_reason         # why, when fault is true
float64 yaw_rate_rad_s      # the body's yaw rate the controller sees (the IMU's gyro, else the
                            # estimate's) [rad/s]
float64 hop_yaw_rate_rad_s  # while hopping (pronk, jump): the mean yaw rate of the last hop,
                            # touchdown to touchdown, which the turning follows; NaN in the other
                            # gaits [rad/s]
