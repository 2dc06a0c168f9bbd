"""Test helper: publishes numbered messages at full rate on the topics the recorder must keep.

    python sequence_publisher.py DURATION_S [--wait-for-subscribers]

joint_states (sensor_msgs/JointState) and joint_commands (nabi_msgs/JointCommand) at 1 kHz,
imu/data (sensor_msgs/Imu) at 800 Hz, each message k carrying k (position[0], position_rad[0],
orientation_covariance[0]) and the header stamp k / rate. Reliable QoS with a history of 1000
(1 s at 1 kHz): a subscriber that the machine leaves without CPU for longer than the history
lasts loses what the publisher can no longer resend, whoever it is (measured: with depth 10, a
recorder stopped for 0.5 s loses ~320 messages; with 1000, none), so a deep history keeps the
test about the recorder, not about the machine's load. A recorder that cannot keep up on
average still loses messages and fails. A timer catches up with the schedule, so the average
rate is exact whatever the timer jitter. Prints the counts as JSON when done.
"""
import json
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState

from nabi_msgs.msg import JointCommand

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
STREAMS = (("joint_states", JointState, 1000.0), ("joint_commands", JointCommand, 1000.0),
           ("imu/data", Imu, 800.0))


def numbered(kind, k: int, rate_hz: float):
    ns = round(k * 1e9 / rate_hz)
    if kind is JointState:
        msg = JointState(name=["a"], position=[float(k)], velocity=[0.0], effort=[0.0])
    elif kind is JointCommand:
        msg = JointCommand(name=["a"], mode=[3], position_rad=[float(k)], velocity_rad_s=[0.0], effort_nm=[0.0],
                           kp_nm_per_rad=[0.0], kd_nm_s_per_rad=[0.0])
    else:
        msg = Imu()
        msg.orientation_covariance[0] = float(k)
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 10**9, ns % 10**9
    return msg


def main() -> int:
    duration_s = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("sequence_publisher")
    pubs = [(node.create_publisher(kind, topic, QOS), kind, rate) for topic, kind, rate in STREAMS]
    while any(p.get_subscription_count() == 0 for p, _, _ in pubs):
        rclpy.spin_once(node, timeout_sec=0.05)
    end_wait = time.monotonic() + 0.5  # let the subscriptions settle
    while time.monotonic() < end_wait:
        rclpy.spin_once(node, timeout_sec=0.05)
    counts = [0] * len(pubs)
    start = time.monotonic()

    def tick():
        elapsed = min(time.monotonic() - start, duration_s)
        for i, (pub, kind, rate) in enumerate(pubs):
            due = int(elapsed * rate)
            while counts[i] < due:
                pub.publish(numbered(kind, counts[i], rate))
                counts[i] += 1

    node.create_timer(0.005, tick)
    while time.monotonic() - start < duration_s + 0.05:
        rclpy.spin_once(node, timeout_sec=0.05)
    tick()
    print(json.dumps({topic: n for (topic, _, _), n in zip(STREAMS, counts)}), flush=True)
    # the writers stay until the subscribers hold the last messages (reliable delivery)
    for pub, _, _ in pubs:
        pub.wait_for_all_acked(Duration(seconds=30))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
