# Parameters of nabi_sim's sim_node in `scripts/nabi sim` (declared, described and range-checked
# in nabi_sim/sim_node.py: SimNode.PARAMS). The start script's options override these:
# --seed -> seed, --headless/--viewer -> headless/viewer, --duration -> duration_s.
/**:
  ros__parameters:
    control_period_s: 0.001        # state published, command latched every 1 ms [s]
    imu_rate_hz: 400.0             # VN-100 as used on NABi-2 (800 Hz / 2) [Hz]
    # realtime never waits for the controller, as the robot does not (`nabi sim --clock`, default
    # realtime, sets this); lockstep waits for the answer to every state (deterministic for a
    # seed; tests and benchmarks), paced at max_real_time_factor x real time.
    clock_mode: realtime           # realtime (wall-clock paced) or lockstep (waits for answers)
    max_real_time_factor: 1.0      # lockstep: at most this x real time; 0 = as fast as possible
    lockstep_timeout_s: 0.1        # lockstep: wall time to wait for an answer [s]
    keyframe: stand                # initial pose: stand, pronk or rest
    # the command limits (torque, gains, velocity, joint positions, command timeout) are the
    # robot's: hardware_config names its hardware YAML ('' = nabi_hw's shipped one)
    hardware_config: ""
    # sim/ground_truth [Hz]: the true base pose and twist, for analysis (4 ms resolution: a
    # hop's apex within 0.02 mm); recorded, at 1 kHz it cost the simulator and the recorder
    # about 0.1 core
    ground_truth_rate_hz: 250.0
    # sim/contacts [Hz]: the true contacts, for analysis (4 ms resolution); recorded, each
    # message cost the simulator's loop and the recorder tens of microseconds at 1 kHz
    contacts_rate_hz: 250.0
    # /tf [Hz]: the true base pose as world -> base_link_truth, for a 3D viewer beside the
    # estimator's odom -> base_link (also 50 Hz); 0: none
    tf_rate_hz: 50.0
    clock_rate_hz: 250.0           # /clock [Hz]: each use_sim_time node wakes for every one
    actuator_status_rate_hz: 100.0 # actuator_status [Hz]
    diagnostics_rate_hz: 2.0       # diagnostics [Hz]
    headless: true
    viewer: false
