# Parameters of nabi_estimation's estimator_node in `scripts/nabi sim` (declared and described
# in the node; its defaults apply to every key not given here).
/**:
  ros__parameters:
    # the time of every estimate is its IMU sample's stamp: no simulated clock to follow
    use_sim_time: false
    # the feet stand on a horizontal plane when in contact (the filters' ground-height
    # measurement); false on terrain that is not flat
    flat_ground: true
    # the filters' noise figures: the simulator's own (its IMU, its exact kinematics), so that
    # the covariance on odom is honest against sim/ground_truth; the robot keeps the defaults
    noise_model: simulator
