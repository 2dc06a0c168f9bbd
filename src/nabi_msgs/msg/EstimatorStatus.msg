# Health of the state estimator.
std_msgs/Header header
string estimator            # "ekf" or "kinematic"
bool healthy                # false between a detected divergence and the reset that clears it
uint32 reset_count          # resets since start
string last_reset_reason    # why the last reset happened; "" if none
string[] foot_name          # "front", "back"
bool[] foot_in_contact      # contact used by the last update
float64[] innovation_norm_m # norm of the last foot-position innovation [m] per foot
float64[] nis               # normalised innovation squared of the last update per foot
float64 position_std_m      # sqrt of the largest eigenvalue of the position covariance [m]
float64 velocity_std_m_s    # same for velocity [m/s]
float64 step_time_us        # time of the last filter step [us]
