"""nabi_ros.cdr and nabi_ros.cdr_decode against rclpy's own serializer: every encoder's bytes
deserialize to the message built the ordinary way, the decoders read what rclpy serializes (any
frame id, names and lengths, so every alignment case) into records whose layout is the message
definition's, and malformed bytes give CdrError only."""
import importlib
import math
import random

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from nabi_model.names import JOINT_NAMES, LEG_NAMES
from nabi_msgs.msg import ActuatorStatus, EstimatorStatus, FootContact, GaitState, JointCommand
from nabi_ros import (estimator_health_fields, imu_fields, joint_command_fields, joint_state_fields,
                       odometry_fields, stamp_msg)
from nabi_ros.cdr import (CdrError, ClockEncoder, FootContactEncoder, ImuEncoder, JointCommandEncoder,
                          JointStateEncoder, OdometryEncoder, TransformsEncoder, encode_actuator_status,
                          encode_diagnostic_array, encode_estimator_status, encode_gait_state, split_stamp)
from nabi_ros.cdr_decode import (ESTIMATOR_HEALTH_LAYOUT, IMU_LAYOUT, JOINT_COMMAND_LAYOUT, JOINT_STATE_LAYOUT,
                                 ODOMETRY_LAYOUT, EstimatorHealthRecord, ImuRecord, JointCommandDecoder,
                                 JointCommandRecord, JointStateDecoder, JointStateRecord, OdometryRecord,
                                 decode_estimator_health, decode_imu, decode_joint_command, decode_joint_state,
                                 decode_odometry)

STAMPS_S = [0.0, 0.001, 1.5, 12.000999999, 7.9999999996, 1e6 + 0.25]


def test_split_stamp_matches_stamp_msg():
    for t in STAMPS_S + [float("nan"), float("inf")]:
        m = stamp_msg(t)
        assert split_stamp(t) == (m.sec, m.nanosec)


@pytest.mark.parametrize("t_s", STAMPS_S)
def test_clock(t_s):
    assert deserialize_message(ClockEncoder().encode(split_stamp(t_s)), Clock) == Clock(clock=stamp_msg(t_s))


@pytest.mark.parametrize("frame_id", ["", "b", "base_link"])
def test_joint_state_any_frame_and_values(frame_id):
    rng = np.random.default_rng(1)
    enc = JointStateEncoder(JOINT_NAMES, frame_id)
    for t_s in STAMPS_S:
        q, qd, tau = (rng.normal(size=6).tolist() for _ in range(3))
        expected = JointState(name=list(JOINT_NAMES), position=q, velocity=qd, effort=tau)
        expected.header.stamp, expected.header.frame_id = stamp_msg(t_s), frame_id
        data = enc.encode(split_stamp(t_s), q, qd, tau)
        assert deserialize_message(data, JointState) == expected
        assert len(data) == enc.size_bytes


def test_odometry():
    rng = np.random.default_rng(2)
    enc = OdometryEncoder("world", "base_link")
    for t_s in STAMPS_S:
        p, o, v, w = rng.normal(size=3), rng.normal(size=4), rng.normal(size=3), rng.normal(size=3)
        expected = Odometry(child_frame_id="base_link")
        expected.header.stamp, expected.header.frame_id = stamp_msg(t_s), "world"
        pose, twist = expected.pose.pose, expected.twist.twist
        pose.position.x, pose.position.y, pose.position.z = p.tolist()
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = o.tolist()
        twist.linear.x, twist.linear.y, twist.linear.z = v.tolist()
        twist.angular.x, twist.angular.y, twist.angular.z = w.tolist()
        data = enc.encode(split_stamp(t_s), p.tolist(), o.tolist(), v.tolist(), w.tolist())
        assert deserialize_message(data, Odometry) == expected


def test_odometry_with_covariances_and_the_next_without():
    rng = np.random.default_rng(9)
    enc = OdometryEncoder("odom", "base_link")
    pose_cov, twist_cov = rng.normal(size=36).tolist(), rng.normal(size=36).tolist()
    values = [rng.normal(size=k).tolist() for k in (3, 4, 3, 3)]
    got = deserialize_message(enc.encode((4, 5), *values, pose_cov, twist_cov), Odometry)
    assert list(got.pose.covariance) == pose_cov and list(got.twist.covariance) == twist_cov
    assert [got.pose.pose.position.x, got.twist.twist.angular.z] == [values[0][0], values[3][2]]
    # covariances are kept until given again (the estimator gives them every time)
    again = deserialize_message(enc.encode((4, 6), *values), Odometry)
    assert list(again.pose.covariance) == pose_cov


def test_message_fields_give_what_the_decoders_give():
    rng = random.Random(10)
    for _ in range(50):
        js = JointState(name=[rng.choice(JOINT_NAMES) for _ in range(rng.randint(0, 6))])
        js.position = [rng.random() for _ in js.name]
        js.velocity = [rng.random() for _ in js.name]
        js.header.stamp.sec, js.header.stamp.nanosec = rng.randint(0, 99), rng.randint(0, 999_999_999)
        assert joint_state_fields(js) == decode_joint_state(serialize_message(js))
        imu = Imu()
        imu.orientation.y, imu.angular_velocity.z, imu.linear_acceleration.x = (rng.random() for _ in range(3))
        assert imu_fields(imu) == decode_imu(serialize_message(imu))
        odom = Odometry()
        odom.pose.pose.position.z, odom.twist.twist.linear.y = rng.random(), rng.random()
        assert odometry_fields(odom) == decode_odometry(serialize_message(odom))
        cmd = random_command(rng)
        assert joint_command_fields(cmd) == decode_joint_command(serialize_message(cmd))


def test_imu():
    rng = np.random.default_rng(3)
    enc = ImuEncoder("base_link")
    for t_s in STAMPS_S:
        cols = [rng.normal(size=k).tolist() for k in (4, 9, 3, 9, 3, 9)]
        expected = Imu()
        expected.header.stamp, expected.header.frame_id = stamp_msg(t_s), "base_link"
        o, w, a = expected.orientation, expected.angular_velocity, expected.linear_acceleration
        o.x, o.y, o.z, o.w = cols[0]
        w.x, w.y, w.z = cols[2]
        a.x, a.y, a.z = cols[4]
        expected.orientation_covariance = cols[1]
        expected.angular_velocity_covariance = cols[3]
        expected.linear_acceleration_covariance = cols[5]
        assert deserialize_message(enc.encode(split_stamp(t_s), *cols), Imu) == expected


@pytest.mark.parametrize("frame_id", ["", "world", "odom"])
def test_foot_contact(frame_id):
    enc = FootContactEncoder(LEG_NAMES, "ground_truth", frame_id)
    for contact in ([True, False], [False, True], [True, True], [False, False]):
        p = [float(c) for c in contact]
        f = [12.5 * c for c in contact]
        expected = FootContact(name=list(LEG_NAMES), in_contact=contact, probability=p,
                               normal_force_n=f, source="ground_truth")
        expected.header.stamp, expected.header.frame_id = stamp_msg(3.25), frame_id
        assert deserialize_message(enc.encode(split_stamp(3.25), contact, p, f), FootContact) == expected


def random_command(rng: random.Random) -> JointCommand:
    n = rng.randint(0, 7)

    def column(k):
        return [rng.uniform(-1e3, 1e3) for _ in range(k)]
    names = [rng.choice(list(JOINT_NAMES) + ["", "x", "hip_yaw_ünicode"]) for _ in range(n)]
    # lengths that disagree are the validation's business; the decoder reads what is there
    lengths = [n if rng.random() < 0.8 else rng.randint(0, 7) for _ in range(6)]
    msg = JointCommand(name=names, mode=[rng.randint(0, 255) for _ in range(lengths[0])],
                       position_rad=column(lengths[1]), velocity_rad_s=column(lengths[2]),
                       effort_nm=column(lengths[3]), kp_nm_per_rad=column(lengths[4]),
                       kd_nm_s_per_rad=column(lengths[5]))
    msg.header.frame_id = "f" * rng.randint(0, 9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = rng.randint(-5, 10**6), rng.randint(0, 999_999_999)
    return msg


def test_joint_command_decoder_reads_what_rclpy_writes():
    rng = random.Random(5)
    for _ in range(500):
        msg = random_command(rng)
        got = decode_joint_command(serialize_message(msg))
        assert got.stamp == (msg.header.stamp.sec, msg.header.stamp.nanosec)
        assert list(got.name) == list(msg.name) and got.mode == list(msg.mode)
        for field in ("position_rad", "velocity_rad_s", "effort_nm", "kp_nm_per_rad", "kd_nm_s_per_rad"):
            assert list(getattr(got, field)) == list(getattr(msg, field))


def test_joint_command_encoder():
    rng = np.random.default_rng(7)
    enc = JointCommandEncoder(JOINT_NAMES)
    for t_s in STAMPS_S:
        mode = rng.integers(0, 5, 6).tolist()
        cols = [rng.normal(size=6).tolist() for _ in range(5)]
        expected = JointCommand(name=list(JOINT_NAMES), mode=mode, position_rad=cols[0],
                                velocity_rad_s=cols[1], effort_nm=cols[2], kp_nm_per_rad=cols[3],
                                kd_nm_s_per_rad=cols[4])
        expected.header.stamp = stamp_msg(t_s)
        assert deserialize_message(enc.encode(split_stamp(t_s), mode, *cols), JointCommand) == expected


def test_joint_state_imu_odometry_decoders_read_what_rclpy_writes():
    rng = random.Random(8)
    for _ in range(200):
        n = rng.randint(0, 8)
        js = JointState(name=[rng.choice(["a", "knee", "", "hip_pitch"]) for _ in range(n)],
                        position=[rng.uniform(-9, 9) for _ in range(n)],
                        velocity=[rng.uniform(-9, 9) for _ in range(rng.choice([0, n]))],
                        effort=[rng.uniform(-9, 9) for _ in range(rng.choice([0, n, 1]))])
        js.header.frame_id = "x" * rng.randint(0, 7)
        js.header.stamp.sec, js.header.stamp.nanosec = rng.randint(0, 9999), rng.randint(0, 999_999_999)
        got = decode_joint_state(serialize_message(js))
        assert got.stamp == (js.header.stamp.sec, js.header.stamp.nanosec) and list(got.name) == js.name
        assert (list(got.position), list(got.velocity), list(got.effort)) == (
            list(js.position), list(js.velocity), list(js.effort))

        imu = Imu()
        imu.header.frame_id = "y" * rng.randint(0, 7)
        values = [rng.uniform(-9, 9) for _ in range(10)]
        o, w, a = imu.orientation, imu.angular_velocity, imu.linear_acceleration
        o.x, o.y, o.z, o.w, w.x, w.y, w.z, a.x, a.y, a.z = values
        imu.orientation_covariance = [rng.random() for _ in range(9)]
        imu.linear_acceleration_covariance = [rng.random() for _ in range(9)]
        got = decode_imu(serialize_message(imu))
        assert list(got.orientation_xyzw) + list(got.angular_velocity_rad_s) + list(
            got.linear_acceleration_m_s2) == values

        odom = Odometry(child_frame_id="c" * rng.randint(0, 9))
        odom.header.frame_id = "o" * rng.randint(0, 7)
        values = [rng.uniform(-9, 9) for _ in range(13)]
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        v, w = odom.twist.twist.linear, odom.twist.twist.angular
        p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z = values
        odom.pose.covariance = [rng.random() for _ in range(36)]
        odom.twist.covariance = [rng.random() for _ in range(36)]
        got = decode_odometry(serialize_message(odom))
        assert list(got.position_m) + list(got.orientation_xyzw) + list(got.linear_m_s) + list(
            got.angular_rad_s) == values


def corrupt_versions(data: bytes, rng: random.Random, count: int = 1500):
    yield from (data[:cut] for cut in range(len(data)))  # every truncation
    for _ in range(count):  # random bytes changed
        bad = bytearray(data)
        for _ in range(rng.randint(1, 6)):
            bad[rng.randrange(4, len(bad))] = rng.randrange(256)
        yield bytes(bad)


@pytest.mark.parametrize("frame_id", ["", "odom", "abc"])
def test_diagnostic_array(frame_id):
    """Every string length (so every padding case), a status without values, non-ASCII text,
    values that are not strings (str()'d) or None (empty)."""
    rng = random.Random(11)
    statuses = []
    for k in range(4):
        values = [("k" * rng.randrange(0, 7), "v" * rng.randrange(0, 9)) for _ in range(rng.randrange(0, 6))]
        statuses.append((k, "n" * rng.randrange(0, 5), "m" * k, "h" * rng.randrange(0, 4), values))
    statuses.append((DiagnosticStatus.ERROR, "bus: ünï", "fault: çø", "", [("x", 1.5), ("none", None)]))
    for stamp in [(0, 0), (12, 999_999_999)]:
        got = deserialize_message(encode_diagnostic_array(stamp, statuses, frame_id), DiagnosticArray)
        expected = DiagnosticArray(status=[DiagnosticStatus(
            level=level if isinstance(level, bytes) else bytes([level]), name=name, message=message,
            hardware_id=hardware_id,
            values=[KeyValue(key=key, value="" if value is None else str(value)) for key, value in values])
            for level, name, message, hardware_id, values in statuses])
        expected.header.stamp.sec, expected.header.stamp.nanosec = stamp
        expected.header.frame_id = frame_id
        assert got == expected
    assert deserialize_message(encode_diagnostic_array((1, 2), []), DiagnosticArray).status == []
    with pytest.raises(CdrError, match="not a byte"):
        encode_diagnostic_array((0, 0), [(256, "n", "m", "h", [])])
    with pytest.raises(CdrError, match="not a byte"):
        encode_diagnostic_array((0, 0), [(b"\x00\x01", "n", "m", "h", [])])


@pytest.mark.parametrize("seed", range(6))
def test_estimator_status_gait_state_and_actuator_status(seed):
    """Random strings (every padding case), sequence lengths 0-3, values of either sign."""
    rng = random.Random(seed)

    def text():
        return "".join(rng.choice("abcé_") for _ in range(rng.randrange(0, 7)))

    def floats(n):
        return [rng.uniform(-1e3, 1e3) for _ in range(n)]

    stamp, n = (rng.randrange(0, 2**31), rng.randrange(0, 10**9)), rng.randrange(0, 4)
    status = dict(estimator=text(), healthy=rng.random() < 0.5, reset_count=rng.randrange(0, 2**32),
                  last_reset_reason=text(), foot_name=[text() for _ in range(n)],
                  foot_in_contact=[rng.random() < 0.5 for _ in range(n)], innovation_norm_m=floats(n),
                  nis=floats(rng.randrange(0, 4)), position_std_m=floats(1)[0],
                  velocity_std_m_s=floats(1)[0], step_time_us=floats(1)[0], health_reason=text(),
                  mean_nis_per_dof=floats(1)[0], ground_innovation_m=floats(n),
                  ground_rejected_count=rng.randrange(0, 2**32))
    frame_id = text()
    got = deserialize_message(encode_estimator_status(stamp, frame_id=frame_id, **status), EstimatorStatus)
    expected = EstimatorStatus(**status)
    expected.header.stamp.sec, expected.header.stamp.nanosec = stamp
    expected.header.frame_id = frame_id
    assert got == expected
    health = decode_estimator_health(serialize_message(expected))
    assert health == EstimatorHealthRecord(stamp, status["estimator"], status["healthy"],
                                           status["health_reason"])
    assert estimator_health_fields(expected) == health  # (bytes in another encapsulation)

    event_stamp = (rng.randrange(0, 2**31), rng.randrange(0, 10**9))
    state = dict(gait=text(), phase=text(), last_event=text(), event_count=rng.randrange(0, 2**32),
                 fault=rng.random() < 0.5, fault_reason=text())
    linear, angular = floats(3), floats(3)
    state.update(yaw_rate_rad_s=floats(1)[0], hop_yaw_rate_rad_s=floats(1)[0])
    got = deserialize_message(encode_gait_state(stamp, last_event_stamp=event_stamp, cmd_vel_linear=linear,
                                                cmd_vel_angular=angular, frame_id=frame_id, **state), GaitState)
    expected = GaitState(**state)
    expected.header.stamp.sec, expected.header.stamp.nanosec = stamp
    expected.header.frame_id = frame_id
    expected.last_event_stamp.sec, expected.last_event_stamp.nanosec = event_stamp
    expected.cmd_vel.linear.x, expected.cmd_vel.linear.y, expected.cmd_vel.linear.z = linear
    expected.cmd_vel.angular.x, expected.cmd_vel.angular.y, expected.cmd_vel.angular.z = angular
    assert got == expected

    n = rng.randrange(0, 7)
    status = dict(name=[text() for _ in range(n)], torque_enable=[rng.randrange(0, 4) for _ in range(n)],
                  mode=[rng.randrange(0, 256) for _ in range(n)],
                  **{k: floats(n) for k in ("current_a", "torque_nm", "bus_voltage_v", "winding_temperature_c",
                                            "powerstage_temperature_c", "ic_temperature_c")},
                  error_bits=[rng.randrange(0, 2**32) for _ in range(n)],
                  warning_bits=[rng.randrange(0, 2**32) for _ in range(n)])
    fields = dict(status)
    got = deserialize_message(encode_actuator_status(stamp, fields.pop("name"), frame_id=frame_id, **fields),
                              ActuatorStatus)
    expected = ActuatorStatus(**status)
    expected.header.stamp.sec, expected.header.stamp.nanosec = stamp
    expected.header.frame_id = frame_id
    assert got == expected


@pytest.mark.parametrize("decode, message", [
    (decode_joint_command, lambda rng: random_command(rng)),
    (decode_joint_state, lambda rng: JointState(name=list(JOINT_NAMES), position=[1.0] * 6,
                                                velocity=[2.0] * 6, effort=[3.0] * 6)),
    (decode_imu, lambda rng: Imu()),
    (decode_odometry, lambda rng: Odometry(child_frame_id="base_link")),
])
def test_malformed_bytes_give_cdr_error_only(decode, message):
    rng = random.Random(6)
    data = serialize_message(message(rng))
    for bad in corrupt_versions(data, rng):  # a typed error or some decoded fields, nothing else
        try:
            decode(bad)
        except CdrError:
            pass
    with pytest.raises(CdrError, match="little-endian"):
        decode(b"\x00\x00\x00\x00" + data[4:])


def test_absurd_counts_are_refused_before_reading():
    with pytest.raises(CdrError, match="strings in"):
        decode_joint_command(CDR_HEADER_AND_HUGE_COUNT)


CDR_HEADER_AND_HUGE_COUNT = b"\x00\x01\x00\x00" + bytes(8) + b"\x01\x00\x00\x00\x00\x00\x00\x00" + \
    b"\xff\xff\xff\x7f" + bytes(16)


def outcome(decode, data: bytes):
    """What a decoder makes of some bytes: its fields (repr: NaN equals NaN) or its CdrError."""
    try:
        return repr(decode(data))
    except CdrError as exc:
        return f"CdrError: {exc}"


def random_joint_state(rng: random.Random) -> JointState:
    n = rng.randint(0, 8)
    js = JointState(name=[rng.choice(["a", "knee", "", "hip_pitch", "kneE"]) for _ in range(n)],
                    position=[rng.choice([rng.uniform(-9, 9), math.nan, -0.0]) for _ in range(n)],
                    velocity=[rng.uniform(-9, 9) for _ in range(rng.choice([0, n]))],
                    effort=[rng.uniform(-9, 9) for _ in range(rng.choice([0, n, 1]))])
    js.header.frame_id = "x" * rng.randint(0, 7)
    js.header.stamp.sec, js.header.stamp.nanosec = rng.randint(0, 9999), rng.randint(0, 999_999_999)
    return js


@pytest.mark.parametrize("remembering, full, message", [
    (JointStateDecoder, decode_joint_state, random_joint_state),
    (JointCommandDecoder, decode_joint_command, lambda rng: random_command(rng)),
])
def test_a_remembered_layout_decodes_what_the_full_decoder_does(remembering, full, message):
    """Streams of one layout (the fast path after the first), of changing layouts (names of the
    same length but other letters, other lengths: the full decoder again), and corrupt versions
    of a message right after its good self: the same fields or the same CdrError every time."""
    rng = random.Random(11)
    decode = remembering()
    for _ in range(60):
        msg = message(rng)
        stream = [msg]
        for _ in range(rng.randint(1, 5)):  # the same layout, other numbers and stamps
            later = message(rng)
            later.name, later.header.frame_id = msg.name, msg.header.frame_id
            for field in later.get_fields_and_field_types():
                if field not in ("header", "name"):
                    values = getattr(msg, field)
                    setattr(later, field, [rng.randrange(256) if field == "mode" else rng.uniform(-5, 5)
                                           for _ in values])
            later.header.stamp.sec = rng.randint(0, 9999)
            stream.append(later)
        for m in stream:
            data = serialize_message(m)
            assert outcome(decode, data) == outcome(full, data)
    good = serialize_message(message(rng))
    for bad in corrupt_versions(good, rng, count=600):
        decode(good)  # remembered
        assert outcome(decode, bad) == outcome(full, bad)
    decode(good)
    assert outcome(decode, b"\x00\x00\x00\x00" + good[4:]).startswith("CdrError")


def test_a_remembered_layout_takes_the_fast_path():
    """The point of it: after the first message, a stream of one layout is not walked again."""
    decode = JointStateDecoder()
    enc = JointStateEncoder(JOINT_NAMES, "base_link")
    for k in range(50):
        got = decode(enc.encode((k, 0), [0.1 * k] * 6, [0.2] * 6, [0.3] * 6))
        assert got.stamp == (k, 0) and got.position == (0.1 * k,) * 6
    assert decode.slow_decodes == 1
    renamed = JointStateEncoder(("a",) * 6, "base_link")
    assert decode(renamed.encode((1, 0), [0.0] * 6, [0.0] * 6, [0.0] * 6)).name == ("a",) * 6
    assert decode.slow_decodes == 2


@pytest.mark.parametrize("frames", [
    [("odom", "base_link")],
    [("base_link", "front_hip"), ("front_hip", "front_femur"), ("front_femur", "front_tibia"),
     ("a", "bcdefgh"), ("world", "base_link_truth")],
])
def test_transforms(frames):
    """tf2_msgs/TFMessage (every frame-name length, so every alignment after a string)."""
    from tf2_msgs.msg import TFMessage
    rng = np.random.default_rng(len(frames))
    enc = TransformsEncoder(frames)
    for t in STAMPS_S[:3]:
        translations = rng.normal(size=(len(frames), 3)).tolist()
        rotations = rng.normal(size=(len(frames), 4)).tolist()
        times = [t + 0.001 * i for i in range(len(frames))]
        msg = deserialize_message(enc.encode([split_stamp(ti) for ti in times], translations,
                                             rotations), TFMessage)
        assert len(msg.transforms) == len(frames)
        for tf, (parent, child), ti, p, r in zip(msg.transforms, frames, times, translations, rotations):
            assert (tf.header.frame_id, tf.child_frame_id) == (parent, child)
            assert tf.header.stamp == stamp_msg(ti)
            v, q = tf.transform.translation, tf.transform.rotation
            assert [v.x, v.y, v.z] == p and [q.x, q.y, q.z, q.w] == r


# --- the decoders' layouts against the message definitions --------------------------------------

DECODED = [  # layout, record, decoder, the fallback's conversion of an rclpy message
    (JOINT_STATE_LAYOUT, JointStateRecord, decode_joint_state, joint_state_fields),
    (JOINT_COMMAND_LAYOUT, JointCommandRecord, decode_joint_command, joint_command_fields),
    (IMU_LAYOUT, ImuRecord, decode_imu, imu_fields),
    (ODOMETRY_LAYOUT, OdometryRecord, decode_odometry, odometry_fields),
    (ESTIMATOR_HEALTH_LAYOUT, EstimatorHealthRecord, decode_estimator_health, estimator_health_fields),
]
LEAF_TYPES = {"std_msgs/Header", "geometry_msgs/Quaternion", "geometry_msgs/Vector3", "geometry_msgs/Point"}


def message_type(name: str):
    """The rclpy class of package/msg/Name or package/Name."""
    parts = name.split("/")
    return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[-1])


def field_at(msg, path: str):
    for part in path.split("."):
        msg = getattr(msg, part)
    return msg


def flattened_fields(msg_type, prefix: str = ""):
    """(dotted path, rosidl type) of every field, nested messages opened down to LEAF_TYPES."""
    for name, type_name in msg_type.get_fields_and_field_types().items():
        if "/" in type_name and type_name not in LEAF_TYPES and "<" not in type_name:
            yield from flattened_fields(message_type(type_name), f"{prefix}{name}.")
        else:
            yield f"{prefix}{name}", type_name


def value_at(msg, path: str, type_name: str):
    """What a record holds for this field of an rclpy message."""
    msg = field_at(msg, path)
    if type_name == "std_msgs/Header":
        return msg.stamp.sec, msg.stamp.nanosec
    if type_name == "geometry_msgs/Quaternion":
        return msg.x, msg.y, msg.z, msg.w
    if type_name in ("geometry_msgs/Vector3", "geometry_msgs/Point"):
        return msg.x, msg.y, msg.z
    if type_name == "sequence<uint8>":
        return list(msg)
    if type_name.startswith("sequence<"):
        return tuple(msg)
    return msg


@pytest.mark.parametrize("layout, record, decode, fields", DECODED, ids=[d[0].message for d in DECODED])
def test_decoder_layouts_are_the_message_definitions(layout, record, decode, fields):
    """Fails when a .msg (or a standard message) gains, loses, reorders or retypes a field the
    decoder walks, until its layout, record and decoder follow."""
    definition = list(flattened_fields(message_type(layout.message)))
    declared = [(f.path, f.type) for f in layout.fields]
    if layout.complete:
        assert declared == definition
    else:
        assert declared == definition[:len(declared)]
    assert record._fields == tuple(f.record_field for f in layout.fields if f.record_field)


def random_message(layout, rng: random.Random):
    if layout is JOINT_COMMAND_LAYOUT:
        return random_command(rng)
    if layout is JOINT_STATE_LAYOUT:
        return random_joint_state(rng)
    msg = message_type(layout.message)()
    msg.header.stamp.sec, msg.header.stamp.nanosec = rng.randint(0, 9999), rng.randint(0, 999_999_999)
    for f in layout.fields[1:]:
        if f.type.startswith("geometry_msgs/"):
            leaf = field_at(msg, f.path)
            for axis in ("x", "y", "z", "w") if f.type.endswith("Quaternion") else ("x", "y", "z"):
                setattr(leaf, axis, rng.uniform(-9, 9))
        elif f.type == "string":
            setattr(msg, f.path, "s" * rng.randint(0, 5))
        elif f.type == "boolean":
            setattr(msg, f.path, rng.random() < 0.5)
    return msg


@pytest.mark.parametrize("layout, record, decode, fields", DECODED, ids=[d[0].message for d in DECODED])
def test_records_hold_the_fields_their_layout_names(layout, record, decode, fields):
    """decode (the bytes) and fields (an rclpy message, the fallback) both give the record that
    the layout's paths pick out of the message."""
    rng = random.Random(12)
    for _ in range(30):
        msg = random_message(layout, rng)
        expected = record(*(value_at(msg, f.path, f.type) for f in layout.fields if f.record_field))
        for got in (decode(serialize_message(msg)), fields(msg)):
            assert type(got) is record
            assert repr(got) == repr(expected)  # (NaN equals NaN)
