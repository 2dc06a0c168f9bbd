# NABi-2 hardware: what is wired where, and the limits the hardware managers enforce.
#
# Read by nabi_hw.config.load_hardware_config (bear_manager, imu_manager, and
# `scripts/nabi robot`, which checks that every port below exists before starting anything).
# Validated at start: a wrong or unknown key stops the node with an error naming the key,
# e.g. "chains.front.ids: must list 3 actuator IDs ...". SI units; the unit is in the name.
#
# `bear` holds what both limb chains share (STYLE.md rule 8: one code path, parameterised by
# the leg); a chain may override any `bear` key in its own section.

bear:
  baudrate: 8000000              # bus rate [bit/s]: 8 Mbps, the BEAR standard
  reply_timeout_s: 0.005         # longest wait for the replies of one bus exchange (derivation:
                                 # src/nabi_hw/README.md, "Timeouts")
  retries: 1                     # extra tries of a failed exchange
  lost_after_cycles: 3           # an actuator silent this many cycles in a row gets no retries
  watchdog_timeout_s: 0.05       # the BEAR's own watchdog, programmed into every actuator; the
                                 # second line of defence behind command_timeout_s. 0 = off.
                                 # The actuator enforces it in mode 0 (torque) only.
  torque_constant_nm_per_a: 0.53 # joint torque per q-axis current, output side (32 N m / 60 A)
  # How the BEAR reads p_gain_force / d_gain_force in mode 3 (direct force); the manual gives no
  # unit. a_per_rad: the law is in amperes (gain = kp / K_T); nm_per_rad: in output torque
  # (gain = kp). They differ by 1/K_T = 1.89x. a_per_rad (the law sits on the current loop; an
  # assumption) until the first-power-on procedure in src/nabi_hw/README.md settles it: if the
  # robot reads N m/rad instead, every impedance is 1.89x STIFFER than commanded, so run that
  # procedure, with the robot hanging, before any gait.
  force_gain_unit: a_per_rad
  # The BEAR's rating (Table 3.2: 60 A, 32 N m peak), which the gaits are designed for: the gait
  # controller saturates every foot force at 32 N m (robot.peak_torque_nm) keeping its direction.
  # A lower clamp here cuts each joint on its own and turns the foot force: with 40 A / 20 N m the
  # hardware-in-the-loop robot hopped 0.16 m instead of 0.20 m and directional pronking did not
  # move (docs/BENCHMARKS.md). The simulator applies these same limits (sim_node hardware_config).
  max_current_a: 60.0            # programmed as limit_i_max (all modes) and clamps goal_iq
  max_torque_nm: 32.0            # clamp of torque and feed-forward commands
  max_kp_nm_per_rad: 500.0
  max_kd_nm_s_per_rad: 20.0
  max_velocity_rad_s: 31.4       # BEAR no-load speed; 1.5 x this measured is a fault
  # Joint-frame position limits per joint of a leg, [min, max] rad, or null for a joint that
  # turns continuously (the knee, through its belt and double shin). They must lie inside the
  # ranges of the robot model (src/nabi_msgs/model/nabi2.xml); a test checks it.
  position_limits_rad:
    hip_yaw: [-0.5, 0.5]
    hip_pitch: [-3.05, 3.05]
    knee: null
  command_timeout_s: 0.05        # no fresh joint command for this long -> damping
  measurement_timeout_s: 0.05    # an actuator silent this long is a fault -> damping, disabled
  max_cycle_rate_hz: 1000.0         # bus cycles per second at most; 0 = as fast as the bus answers
  # cycle as soon as the next joint command arrives (never faster than max_cycle_rate_hz),
  # waiting at most this long from the last cycle's start; 0 = on the max_cycle_rate_hz schedule
  command_wait_s: 0.004
  publish_rate_hz: 1000.0        # hw/<chain>/joint_states (and the merged joint_states)
  status_rate_hz: 100.0          # slow poll of status_registers, and actuator_status
  diagnostics_rate_hz: 2.0
  status_registers: [torque_enable, input_voltage, winding_temperature,
                     powerstage_temperature, ic_temperature]

chains:
  # Joint order inside a chain: hip_yaw, hip_pitch, knee (nabi_model.names.leg_joint_names).
  # Joint angle = polarity * (actuator angle - offset_rad).
  front:
    port: /dev/nabi_bear_front   # udev symlink to the chain's USB-RS485 adapter
    ids: [1, 2, 3]
    polarity: [1, 1, 1]
    offsets_rad: [0.0, 0.0, 0.0]
  back:
    port: /dev/nabi_bear_back
    ids: [4, 5, 6]
    polarity: [1, 1, 1]
    offsets_rad: [0.0, 0.0, 0.0]

joint_states:
  # Each chain publishes hw/<chain>/joint_states; the manager of `merged_by` also publishes the
  # combined joint_states (all six joints, JOINT_NAMES order) when both halves are fresh and
  # their stamps lie within max_skew_s of each other. Likewise actuator_status.
  merged_by: front
  max_skew_s: 0.005
  status_max_skew_s: 0.05

imu:
  port: /dev/nabi_imu
  baudrate: 921600               # enough for the configured fields at 800 Hz
  rate_hz: 400.0                 # 400 or 800 (800 Hz / rate divisor)
  frame_id: base_link            # the IMU sits at the body centre, axes along base_link
  read_timeout_s: 0.01
  stale_after_s: 0.5             # no valid packet this long: the link is renegotiated
  # 1-sigma noise, about base_link x, y, z: VN-100 datasheet 0.5 deg roll/pitch, 2 deg heading
  orientation_stddev_rad: [0.0087, 0.0087, 0.035]
  angular_velocity_stddev_rad_s: 0.0035
  linear_acceleration_stddev_m_s2: 0.014
  diagnostics_rate_hz: 2.0
