# Parameters of nabi_estimation's estimator_node in `scripts/nabi sim` (declared and described
# in the node; its defaults apply to every key not given here).
/**:
  ros__parameters:
    use_sim_time: true
