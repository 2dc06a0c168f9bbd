# Parameters of nabi_control's gait_controller in `scripts/nabi sim` (declared and described in
# the node; its defaults apply to every key not given here). `--gait NAME` sets initial_gait.
/**:
  ros__parameters:
    use_sim_time: true
    # the simulated robot stands up by itself once the graph is up (the controller still starts
    # passive and goes through stand-up; `--gait NAME` then enters NAME once standing)
    auto_stand: true
    estimate_source: odom
