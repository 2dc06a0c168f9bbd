"""The merging bear_manager's view of the other chain's joint_states half, from its bytes: a
good half is offered to the merger; one that cannot be decoded, names other joints or carries
vectors that do not match its names is counted (foreign_halves) and never merged: merged, a
short vector would fail the merged message's encoding in the loop, which damps the chain."""
from types import SimpleNamespace

import pytest
from nabi_testing import require

require("rclpy")
from nabi_hw.merge import HalfMerger  # noqa: E402
from nabi_hw.nodes.bear_manager import BearManager  # noqa: E402
from nabi_model.names import LEG_NAMES, leg_joint_names  # noqa: E402
from nabi_ros.cdr import JointStateEncoder  # noqa: E402
from nabi_ros.cdr_decode import JointStateDecoder  # noqa: E402


def manager_state():
    """The attributes _on_half_bytes uses, as BearManager.__init__ sets them."""
    return SimpleNamespace(foreign_halves=0, joint_merger=HalfMerger(LEG_NAMES, 0.005),
                           _publish_merged=lambda: None,
                           _decode_half={leg: JointStateDecoder() for leg in LEG_NAMES})


def half_bytes(names, position, velocity, effort, stamp=(10, 500_000_000)):
    return JointStateEncoder(names).encode(stamp, position, velocity, effort)


def test_a_good_half_is_merged_with_ours():
    state = manager_state()
    back = leg_joint_names("back")
    BearManager._on_half_bytes(state, "back", half_bytes(back, [0.1, 0.2, 0.3], [0.0] * 3, [1.0] * 3))
    state.joint_merger.offer("front", 10.5, ([0.4, 0.5, 0.6], [0.0] * 3, [2.0] * 3))
    stamp, halves = state.joint_merger.combine()
    assert state.foreign_halves == 0
    assert stamp == pytest.approx(10.5)
    assert [list(h[0]) for h in halves] == [[0.4, 0.5, 0.6], [0.1, 0.2, 0.3]]


@pytest.mark.parametrize("data", [
    b"\x00\x01\x00\x00\x07\x00\x00\x00",                                              # truncated
    half_bytes(leg_joint_names("front"), [0.1] * 3, [0.0] * 3, [0.0] * 3),           # other chain
    half_bytes(leg_joint_names("back")[:2], [0.1] * 2, [0.0] * 2, [0.0] * 2),        # two joints
], ids=["undecodable", "other joints", "too few joints"])
def test_a_bad_half_is_counted_and_never_merged(data):
    state = manager_state()
    BearManager._on_half_bytes(state, "back", data)
    state.joint_merger.offer("front", 10.5, ([0.4] * 3, [0.0] * 3, [0.0] * 3))
    assert state.foreign_halves == 1 and state.joint_merger.combine() is None


def test_a_half_whose_vectors_do_not_match_its_names_is_never_merged():
    # JointStateEncoder packs as many values as it is given: a sender with a bug
    from sensor_msgs.msg import JointState
    from rclpy.serialization import serialize_message
    msg = JointState(name=list(leg_joint_names("back")), position=[0.1, 0.2], velocity=[0.0] * 3,
                     effort=[0.0] * 3)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 10, 500_000_000
    state = manager_state()
    BearManager._on_half_bytes(state, "back", serialize_message(msg))
    state.joint_merger.offer("front", 10.5, ([0.4] * 3, [0.0] * 3, [0.0] * 3))
    assert state.foreign_halves == 1 and state.joint_merger.combine() is None
