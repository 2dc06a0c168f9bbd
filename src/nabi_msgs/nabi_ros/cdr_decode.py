"""Decoding of the CDR messages the nodes read every control period (joint states and commands,
IMU, odometry, the estimator's health) into named records, without rclpy's per-message
conversion; JointStateDecoder / JointCommandDecoder also remember a stream's layout, so that
only the numbers are read once its names are known. The encoders and the format are
nabi_ros.cdr's.

Each decoder has a `MessageLayout`: the message's fields in order, with their rosidl types, and
the record field each lands in (None: read past). The records (named tuples: built about as
cheaply as a tuple, read by name) take their fields from these layouts, the float offsets of
the fixed-size messages (Imu, Odometry) are computed from them, not counted by hand, and
test_cdr.py checks every layout against the message definitions (rosidl's
get_fields_and_field_types()), so a field added to a .msg fails a test until its layout and
decoder follow.

Plain Python (struct only): no rclpy import here.
"""
from __future__ import annotations

import struct
from collections import namedtuple
from typing import NamedTuple

from nabi_ros.cdr import _STAMP, _U32, CDR_LE_HEADER, CdrError

_new = tuple.__new__
"""tuple.__new__(Record, values): a record from a tuple at half the cost of Record(*values)."""


# --- records and their layouts ------------------------------------------------------------------

class FieldLayout(NamedTuple):
    """One field of a message as a decoder reads it."""
    path: str                 # dotted path in the message (pose.pose.position)
    type: str                 # as rosidl's get_fields_and_field_types() names it
    record_field: str | None  # the record field it becomes; None: read past


class MessageLayout(NamedTuple):
    """A decoder's view of a message: its fields in order; `complete` False when the decoder
    reads only the first of them (the rest is never read)."""
    message: str              # package/msg/Name
    fields: tuple[FieldLayout, ...]
    complete: bool = True


_HEADER = FieldLayout("header", "std_msgs/Header", "stamp")

_LEAF_FLOATS = {"geometry_msgs/Quaternion": 4, "geometry_msgs/Vector3": 3, "geometry_msgs/Point": 3}


def _float_count(type_name: str) -> int:
    """float64 values of a fixed-size field: a geometry leaf or double[N]."""
    if type_name in _LEAF_FLOATS:
        return _LEAF_FLOATS[type_name]
    if type_name.startswith("double[") and type_name.endswith("]"):
        return int(type_name[7:-1])
    raise ValueError(f"{type_name} is not a fixed run of float64")


def _float_slices(fields: tuple[FieldLayout, ...]) -> tuple[int, tuple[slice, ...]]:
    """(total float64 count, a slice per record field) of a run of fixed float64 fields."""
    slices, at = [], 0
    for f in fields:
        n = _float_count(f.type)
        if f.record_field is not None:
            slices.append(slice(at, at + n))
        at += n
    return at, tuple(slices)


def _record(name: str, layout: MessageLayout, doc: str) -> type:
    """The NamedTuple class of a layout's record fields, in the message's order."""
    record = namedtuple(name, [f.record_field for f in layout.fields if f.record_field is not None],
                        module=__name__)
    record.__doc__ = doc
    return record


def _named_as_in(layout_message: str, fields: tuple[tuple[str, str], ...]) -> MessageLayout:
    """A layout of the header, then fields whose record fields are named as in the message."""
    return MessageLayout(layout_message, (_HEADER, *(FieldLayout(p, t, p) for p, t in fields)))


JOINT_STATE_LAYOUT = _named_as_in("sensor_msgs/msg/JointState", (
    ("name", "sequence<string>"), ("position", "sequence<double>"),
    ("velocity", "sequence<double>"), ("effort", "sequence<double>")))
JointStateRecord = _record("JointStateRecord", JOINT_STATE_LAYOUT, """sensor_msgs/JointState as
    decode_joint_state reads it: stamp (sec, nanosec), name a tuple of str, position, velocity
    and effort tuples of float.""")

JOINT_COMMAND_LAYOUT = _named_as_in("nabi_msgs/msg/JointCommand", (
    ("name", "sequence<string>"), ("mode", "sequence<uint8>"),
    ("position_rad", "sequence<double>"), ("velocity_rad_s", "sequence<double>"),
    ("effort_nm", "sequence<double>"), ("kp_nm_per_rad", "sequence<double>"),
    ("kd_nm_s_per_rad", "sequence<double>")))
JointCommandRecord = _record("JointCommandRecord", JOINT_COMMAND_LAYOUT, """nabi_msgs/JointCommand
    as decode_joint_command reads it: stamp (sec, nanosec), name a tuple of str, mode a list of
    int, the rest tuples of float.""")

IMU_LAYOUT = MessageLayout("sensor_msgs/msg/Imu", (
    _HEADER,
    FieldLayout("orientation", "geometry_msgs/Quaternion", "orientation_xyzw"),
    FieldLayout("orientation_covariance", "double[9]", None),
    FieldLayout("angular_velocity", "geometry_msgs/Vector3", "angular_velocity_rad_s"),
    FieldLayout("angular_velocity_covariance", "double[9]", None),
    FieldLayout("linear_acceleration", "geometry_msgs/Vector3", "linear_acceleration_m_s2"),
    FieldLayout("linear_acceleration_covariance", "double[9]", None),
))
ImuRecord = _record("ImuRecord", IMU_LAYOUT, """sensor_msgs/Imu as decode_imu reads it: stamp
    (sec, nanosec), orientation_xyzw, angular_velocity_rad_s, linear_acceleration_m_s2 (tuples
    of 4, 3, 3 floats; covariances read past).""")
_IMU_FLOATS, (_IMU_ORIENTATION, _IMU_RATE, _IMU_ACCEL) = _float_slices(IMU_LAYOUT.fields[1:])

ODOMETRY_LAYOUT = MessageLayout("nav_msgs/msg/Odometry", (
    _HEADER,
    FieldLayout("child_frame_id", "string", None),
    FieldLayout("pose.pose.position", "geometry_msgs/Point", "position_m"),
    FieldLayout("pose.pose.orientation", "geometry_msgs/Quaternion", "orientation_xyzw"),
    FieldLayout("pose.covariance", "double[36]", None),
    FieldLayout("twist.twist.linear", "geometry_msgs/Vector3", "linear_m_s"),
    FieldLayout("twist.twist.angular", "geometry_msgs/Vector3", "angular_rad_s"),
    FieldLayout("twist.covariance", "double[36]", None),
))
OdometryRecord = _record("OdometryRecord", ODOMETRY_LAYOUT, """nav_msgs/Odometry as
    decode_odometry reads it: stamp (sec, nanosec), position_m, orientation_xyzw (pose in the
    header's frame), linear_m_s, angular_rad_s (twist in the child frame, as the message has
    it); child_frame_id and covariances read past.""")
_ODOM_FLOATS, (_ODOM_POSITION, _ODOM_ORIENTATION, _ODOM_LINEAR, _ODOM_ANGULAR) = \
    _float_slices(ODOMETRY_LAYOUT.fields[2:])

ESTIMATOR_HEALTH_LAYOUT = MessageLayout("nabi_msgs/msg/EstimatorStatus", (
    _HEADER,
    FieldLayout("estimator", "string", "estimator"),
    FieldLayout("healthy", "boolean", "healthy"),
    FieldLayout("health_reason", "string", "health_reason"),
), complete=False)
EstimatorHealthRecord = _record("EstimatorHealthRecord", ESTIMATOR_HEALTH_LAYOUT, """The first
    fields of nabi_msgs/EstimatorStatus, what a controller acts on: stamp (sec, nanosec),
    estimator, healthy, health_reason.""")


def _sequence_tail(layout: MessageLayout) -> tuple[str, ...]:
    """The kinds of the sequences after the names ("u8" or "f64"), for _RememberedLayout."""
    kinds = {"sequence<uint8>": "u8", "sequence<double>": "f64"}
    if layout.fields[1].type != "sequence<string>" or \
            any(f.type not in kinds for f in layout.fields[2:]):
        raise ValueError(f"{layout.message}: not names then uint8/float64 sequences")
    return tuple(kinds[f.type] for f in layout.fields[2:])


# --- decoding ---------------------------------------------------------------------------------
# Offsets are absolute in `data`; alignment counts from the end of the 4-byte header.

class _Reader:
    """Reads one little-endian CDR message front to back; every problem is a CdrError."""

    __slots__ = ("data", "at", "end", "what")

    def __init__(self, data: bytes, what: str):
        if data[:2] != CDR_LE_HEADER[:2]:
            raise CdrError(f"{what}: encapsulation {bytes(data[:2]).hex()} is not little-endian "
                           f"CDR (00 01)")
        self.data, self.at, self.end, self.what = data, 4, len(data), what

    def u32(self) -> int:
        at = self.at + (-(self.at - 4) % 4)
        if at + 4 > self.end:
            raise CdrError(f"{self.what}: truncated ({self.end} bytes)")
        self.at = at + 4
        return _U32.unpack_from(self.data, at)[0]

    def stamp(self) -> tuple[int, int]:
        if self.at + 8 > self.end:  # the header comes first: aligned already
            raise CdrError(f"{self.what}: truncated ({self.end} bytes)")
        value = _STAMP.unpack_from(self.data, self.at)
        self.at += 8
        return value

    def string(self) -> str:
        length = self.u32()
        at, data = self.at, self.data
        if length == 0 or at + length > self.end or data[at + length - 1] != 0:
            raise CdrError(f"{self.what}: malformed string")
        self.at = at + length
        try:
            return data[at:at + length - 1].decode("utf-8")
        except UnicodeDecodeError as exc:
            raise CdrError(f"{self.what}: string is not UTF-8: {exc}") from None

    def header(self) -> tuple[int, int]:
        """std_msgs/Header: the stamp (the frame id is read past)."""
        stamp = self.stamp()
        self.string()
        return stamp

    def boolean(self) -> bool:
        if self.at + 1 > self.end:
            raise CdrError(f"{self.what}: truncated ({self.end} bytes)")
        value = self.data[self.at]
        if value > 1:
            raise CdrError(f"{self.what}: boolean byte {value}")
        self.at += 1
        return bool(value)

    def strings(self) -> tuple[str, ...]:
        count = self.u32()
        if count > (self.end - self.at) // 5:  # a string takes at least 4 + 1 bytes
            raise CdrError(f"{self.what}: {count} strings in {self.end - self.at} bytes")
        return tuple(self.string() for _ in range(count))

    def u8_sequence(self) -> list[int]:
        count = self.u32()
        at = self.at
        if at + count > self.end:
            raise CdrError(f"{self.what}: {count} bytes announced, {self.end - at} left")
        self.at = at + count
        return list(self.data[at:at + count])

    def f64s(self, count: int) -> tuple[float, ...]:
        """`count` float64 (a fixed array, or a sequence's elements after its count)."""
        if not count:
            return ()
        at = self.at + (-(self.at - 4) % 8)
        if count > (self.end - at) // 8:
            raise CdrError(f"{self.what}: {count} float64 announced, {self.end - at} bytes left")
        self.at = at + 8 * count
        return struct.unpack_from(f"<{count}d", self.data, at)

    def f64_sequence(self) -> tuple[float, ...]:
        return self.f64s(self.u32())


def decode_joint_command(data: bytes) -> JointCommandRecord:
    """nabi_msgs/JointCommand bytes -> JointCommandRecord: name a tuple of str, mode a list of
    int, the rest tuples of float.

    Raises CdrError on anything else: another encapsulation (only little-endian CDR is read;
    callers may fall back to rclpy's deserializer), truncated bytes, a count larger than the
    bytes that follow, a string without its NUL or not UTF-8. Lengths are not checked against
    each other here: that is the command validation's job.
    """
    r = _Reader(data, "joint command")
    stamp = r.header()
    return _new(JointCommandRecord, (stamp, r.strings(), r.u8_sequence(), r.f64_sequence(),
                                     r.f64_sequence(), r.f64_sequence(), r.f64_sequence(),
                                     r.f64_sequence()))


def decode_estimator_health(data: bytes) -> EstimatorHealthRecord:
    """nabi_msgs/EstimatorStatus bytes -> EstimatorHealthRecord: the fields a controller acts on
    (the message's first four; the rest is not read). CdrError as decode_joint_command."""
    r = _Reader(data, "estimator status")
    stamp = r.header()
    return _new(EstimatorHealthRecord, (stamp, r.string(), r.boolean(), r.string()))


def decode_joint_state(data: bytes) -> JointStateRecord:
    """sensor_msgs/JointState bytes -> JointStateRecord; CdrError as decode_joint_command."""
    r = _Reader(data, "joint state")
    stamp = r.header()
    return _new(JointStateRecord, (stamp, r.strings(), r.f64_sequence(), r.f64_sequence(),
                                   r.f64_sequence()))


def decode_imu(data: bytes) -> ImuRecord:
    """sensor_msgs/Imu bytes -> ImuRecord (tuples of 4, 3, 3 floats; covariances read past)."""
    r = _Reader(data, "imu")
    stamp = r.header()
    body = r.f64s(_IMU_FLOATS)
    return _new(ImuRecord, (stamp, body[_IMU_ORIENTATION], body[_IMU_RATE], body[_IMU_ACCEL]))


def decode_odometry(data: bytes) -> OdometryRecord:
    """nav_msgs/Odometry bytes -> OdometryRecord (tuples of 3, 4, 3, 3 floats; twist in the
    child frame as the message has it)."""
    r = _Reader(data, "odometry")
    stamp = r.header()
    r.string()  # child_frame_id
    body = r.f64s(_ODOM_FLOATS)
    return _new(OdometryRecord, (stamp, body[_ODOM_POSITION], body[_ODOM_ORIENTATION],
                                 body[_ODOM_LINEAR], body[_ODOM_ANGULAR]))


class _RememberedLayout:
    """A decoder of a message whose strings (frame id, joint names) and sequence lengths do not
    change from one message to the next, as every 1 kHz joint message here: the first message
    goes through the full decoder, which also notes where the names end; a later message whose
    bytes up to there are the same and whose length is the same has the same layout, so its
    numbers come out of one precompiled `struct` unpack instead of a field-by-field walk (the
    names were most of the walk's cost: a string is a length, a check and a UTF-8 decode).
    Anything else -- other names, other lengths, bytes the full decoder refuses -- is walked
    field by field as the full decoder walks it, with its CdrError, and its layout is remembered
    if it decodes. The result
    is always what the full decoder gives for the same bytes (tested on both paths).

    `layout` is the message's (its fields after the names: uint8 or float64 sequences);
    `record` the NamedTuple a message becomes.
    """

    __slots__ = ("_what", "_tail", "_record", "_length", "_prefix_end", "_prefix", "_names",
                 "_struct", "_counts", "_slices", "slow_decodes")

    def __init__(self, what: str, layout: MessageLayout, record: type):
        self._what, self._tail, self._record = what, _sequence_tail(layout), record
        self._length = -1
        self._prefix = b""
        self.slow_decodes = 0  # messages the full decoder read (a new layout, or refused)

    def __call__(self, data: bytes):
        if len(data) == self._length and data[12:self._prefix_end] == self._prefix \
                and data[:2] == CDR_LE_HEADER[:2]:
            values = self._struct.unpack_from(data, self._prefix_end)
            if all(values[at] == n for at, n in self._counts):
                fields = [list(values[a:b]) if kind == "u8" else values[a:b]
                          for kind, a, b in self._slices]
                return _new(self._record, (_STAMP.unpack_from(data, 4), self._names, *fields))
        return self._decode_and_remember(data)

    def _decode_and_remember(self, data: bytes):
        self.slow_decodes += 1
        r = _Reader(data, self._what)
        stamp = r.header()
        names = r.strings()
        prefix_end = r.at
        fields, fmt, counts, slices, n_values = [], ["<"], [], [], 0
        for kind in self._tail:
            at = r.at + (-(r.at - 4) % 4)
            fmt.append("x" * (at - r.at) + "I")
            value = r.u8_sequence() if kind == "u8" else r.f64_sequence()
            count = len(value)
            fields.append(value)
            counts.append((n_values, count))
            n_values += 1
            if kind == "u8":
                fmt.append(f"{count}B")
            elif count:
                first = at + 4 + (-(at + 4 - 4) % 8)
                fmt.append("x" * (first - at - 4) + f"{count}d")
            slices.append((kind, n_values, n_values + count))
            n_values += count
        # (bytes after the last field, as rclpy's serializer pads to 4, are read past by both
        # paths; the same total length is part of the layout)
        self._length = -1  # (the length last: the fast path never sees half a layout)
        self._struct = struct.Struct("".join(fmt))
        self._prefix_end, self._prefix = prefix_end, bytes(data[12:prefix_end])
        self._names, self._counts, self._slices = names, tuple(counts), tuple(slices)
        self._length = len(data)
        return _new(self._record, (stamp, names, *fields))


class JointStateDecoder(_RememberedLayout):
    """decode_joint_state for a stream of joint states of one publisher (see _RememberedLayout):
    about 4x faster per message once the first has been read (bench_cdr.py)."""

    def __init__(self):
        super().__init__("joint state", JOINT_STATE_LAYOUT, JointStateRecord)


class JointCommandDecoder(_RememberedLayout):
    """decode_joint_command for a stream of joint commands (see _RememberedLayout)."""

    def __init__(self):
        super().__init__("joint command", JOINT_COMMAND_LAYOUT, JointCommandRecord)
