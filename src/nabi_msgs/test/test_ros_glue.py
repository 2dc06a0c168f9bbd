"""nabi_ros's one-of-each helpers: the diagnostics builder gives the message a node would have
built field by field, the stamp helpers give what `sec + nanosec * 1e-9` gave, and the QoS
profiles keep the depths and policies the nodes had (DEFAULT_QOS is rclpy's `depth 10`)."""
import random

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from nabi_model.stamps import stamp_pair_s, stamp_s
from nabi_ros import qos, stamp_msg
from nabi_ros.cdr import split_stamp
from nabi_ros.diagnostics import array_bytes, status


def test_array_bytes_are_the_message_built_by_hand():
    """As graph_alarm built its ERROR before: DiagnosticStatus and KeyValue objects."""
    expected = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.ERROR, name="nabi_supervisor: graph", hardware_id="",
        message="node x died; commanding damping and stopping the graph",
        values=[KeyValue(key="dead_node", value="x"), KeyValue(key="exit_status", value="None")])])
    expected.header.stamp = Time(sec=1_765_000_123, nanosec=456_789_012)
    got = array_bytes((1_765_000_123, 456_789_012), [status(
        DiagnosticStatus.ERROR, "nabi_supervisor: graph",
        "node x died; commanding damping and stopping the graph", "",
        [("dead_node", "x"), ("exit_status", str(None))])])
    assert deserialize_message(got, DiagnosticArray) == expected  # (padding bytes may differ)


def test_status_values_from_pairs_or_dict_and_stamp_from_seconds():
    pairs = [("a", 1), ("b", "two"), ("c", 3.5)]
    by_pairs = array_bytes(12.25, [status(DiagnosticStatus.WARN, "n", "m", "h", pairs)])
    by_dict = array_bytes(12.25, [status(DiagnosticStatus.WARN, "n", "m", "h", dict(pairs))])
    assert by_pairs == by_dict == array_bytes(split_stamp(12.25), [
        status(DiagnosticStatus.WARN, "n", "m", "h", tuple(pairs))])
    msg = deserialize_message(by_pairs, DiagnosticArray)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 250_000_000)
    assert [(kv.key, kv.value) for kv in msg.status[0].values] == [("a", "1"), ("b", "two"), ("c", "3.5")]


def test_stamp_helpers_are_the_inline_sum():
    rng = random.Random(4)
    for _ in range(1000):
        sec, nanosec = rng.randint(-5, 2_000_000_000), rng.randint(0, 999_999_999)
        assert stamp_pair_s((sec, nanosec)) == sec + nanosec * 1e-9
        assert stamp_s(Time(sec=sec, nanosec=nanosec)) == sec + nanosec * 1e-9
    assert stamp_s(stamp_msg(1.5)) == 1.5


def test_qos_profiles_keep_their_depths_and_policies():
    reliable, best_effort = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
    expected = {"STATE_QOS": (300, reliable), "LATEST_QOS": (1, best_effort),
                "COMMAND_QOS": (10, best_effort), "TF_QOS": (100, reliable),
                "TF_STATIC_QOS": (1, reliable), "DEFAULT_QOS": (10, reliable),
                "ESTIMATE_QOS": (50, reliable), "ESTIMATOR_IMU_QOS": (800, best_effort),
                "ESTIMATOR_JOINT_QOS": (2000, best_effort), "ALARM_COMMAND_QOS": (10, reliable),
                "CLOCK_READER_QOS": (1, reliable), "ARRIVAL_QOS": (1, reliable)}
    for name, (depth, reliability) in expected.items():
        profile = getattr(qos, name)
        assert (profile.depth, profile.reliability) == (depth, reliability), name
    assert qos.TF_STATIC_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.DESCRIPTION_QOS == qos.TF_STATIC_QOS
    assert qos.DEFAULT_QOS == QoSProfile(depth=10)  # what create_publisher(..., 10) makes
