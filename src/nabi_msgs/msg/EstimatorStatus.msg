# Health of the state estimator.
std_msgs/Header header
string estimator            # "ekf", "invariant_ekf" or "kinematic"
bool healthy                # false on the step that reset, and while the innovations are inconsistent
string health_reason        # why healthy is false; "" when it is true
uint32 reset_count          # resets since start
string last_reset_reason    # why the last reset happened; "" if none
float64 mean_nis_per_dof    # running mean of the normalised innovations squared per dof (1: honest covariance; -1 before the first update)
float64[] ground_innovation_m # flat ground: plane height minus the stance foot's contact height [m]; NaN in the air
uint32 ground_rejected_count # stance-foot ground measurements beyond the gate since start (not flat there)
string[] foot_name          # "front", "back"
bool[] foot_in_contact      # contact used by the last update
float64[] innovation_norm_m # norm of the last foot-position innovation [m] per foot
float64[] nis               # normalised innovation squared of the last update per foot
float64 position_std_m      # sqrt of the largest eigenvalue of the position covariance [m]
float64 velocity_std_m_s    # same for velocity [m/s]
float64 step_time_us        # time of the last filter step [us]
