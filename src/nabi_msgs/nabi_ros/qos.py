"""Every QoS profile of the NABi-2 graph, named; each publisher and subscriber picks one by name.

The shared ones (STATE_QOS, LATEST_QOS, COMMAND_QOS, the tf ones, DEFAULT_QOS) serve every node;
a profile kept by one node or one reader alone (ESTIMATE_QOS, ESTIMATOR_IMU_QOS, ...) is here too,
next to the reason its depth differs from the shared one. Not an algorithm core (it imports
rclpy).
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

# The QoS of every state topic a robot-side node publishes (joint states, IMU, actuator status,
# ground truth): reliable with a deep history, so that a subscriber starved of CPU for a moment
# (a recorder on a loaded computer) gets what it missed re-sent instead of losing it (with depth
# 10 a starved recorder lost 0.5-2 % of the 1 kHz joint states here). 300 (0.3 s at 1 kHz), not
# more: with 1000 the publishing loop stalled for about 3 ms once a second while the middleware
# went through the history (17-25 overruns of the simulator's 1 kHz loop in 10 s against 3-4 with
# 300, interleaved runs; docs/BENCHMARKS.md, Real time).
STATE_QOS = QoSProfile(depth=300, reliability=ReliabilityPolicy.RELIABLE)

# The QoS of a state a loop acts on (the controller's joint states, IMU and estimate; the
# simulator's commands on the wall clock): the latest value only, best effort. A loop
# that fell behind for a moment acts on the newest sample next instead of working through a
# backlog of old ones (ros2_control's real-time buffers; the dissertation's shared memory always
# read the newest value). Best effort because a reliable reader acknowledges what it got: the
# publisher's middleware thread then searches its history (STATE_QOS: 300 samples) for every
# acknowledged sample, at the publishing loop's priority on the loop's core, and those searches
# ran for 0.3-0.7 ms about five times a second in the simulator, holding its 1 kHz loop up
# (perf sched, docs/BENCHMARKS.md "Best-effort loop inputs"). Between processes on one computer
# the samples go through shared memory, where best effort loses one only if the reader's port
# overflows (hundreds of samples unread); a newer one replaces it anyway.
LATEST_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)

# The QoS of the joint commands the bus managers read (and of the other chain's halves the
# merging manager pairs by stamp): best effort as LATEST_QOS, with a short queue, so that a
# command superseded before the node took it is still validated, and counted if refused (with
# depth 1 a malformed command followed 20 ms later by a good one went unseen under load); the
# newest, taken last, is applied.
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


# tf's QoS, as tf2_ros gives its broadcasters: /tf reliable with a history of 100, /tf_static and
# robot_description (robot_state_publisher's) reliable and transient local with one message, so
# that a viewer or a recorder that joins later still gets the latest.
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
TF_STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
DESCRIPTION_QOS = TF_STATIC_QOS

# rclpy's default for a depth of 10 (what `create_publisher(..., 10)` gives: reliable, volatile,
# keep last 10): the low-rate topics nobody acts on in a loop: diagnostics, the estimator's
# status (50 Hz), velocity commands, the gait state an operator watches.
DEFAULT_QOS = QoSProfile(depth=10)

# The estimator's outputs (odom, contacts) and its ground-truth contacts input: reliable with a
# history of 50 (0.125 s of its 400 Hz estimate), as since the estimator's first version
# (d56828d; no measurement chose it, and STATE_QOS's 300 was never tried here): kept, not merged
# into STATE_QOS, so that the estimator's timing stays what docs/BENCHMARKS.md measured.
ESTIMATE_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)

# The estimator's inputs: a second of samples, so a node starved for a moment catches up on every
# one of them (each fused with the joints of its time) instead of losing them in the subscription
# queue. Best effort, as the controller's inputs (LATEST_QOS): the deep history is this reader's
# own, so nothing is lost while the node is behind, and the publishing loop is spared the
# acknowledgements a reliable reader sends.
ESTIMATOR_IMU_QOS = QoSProfile(depth=800, reliability=ReliabilityPolicy.BEST_EFFORT)
ESTIMATOR_JOINT_QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.BEST_EFFORT)

# The supervisor's damping commands when a node died (nabi_bringup.graph_alarm): reliable (not
# COMMAND_QOS's best effort), so that every reader of joint_commands, reliable ones included (a
# test's watcher, the recorder), gets them; 10 deep, as DEFAULT_QOS.
ALARM_COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

# A reader of the newest simulated time only (the supervisor's /clock, reliable as the
# simulator publishes it), and one that only notes that a topic is alive (nabi_bringup
# .hil_operator: raw, never decoded): one sample deep, rclpy's default otherwise.
CLOCK_READER_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
ARRIVAL_QOS = QoSProfile(depth=1)
