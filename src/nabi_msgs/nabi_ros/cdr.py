"""CDR encoding of the messages a robot-side node sends every control period, without rclpy's
per-message conversion. The decoding of the ones it reads (joint states and commands, IMU,
odometry) into named records is nabi_ros.cdr_decode's.

rclpy turns every message into a C struct field by field (and every received one back into
Python objects with an `array.array` per sequence); for the simulator's 1 kHz loop that
conversion, not the DDS write, was most of the per-message cost. The messages here have fixed
strings and sequence lengths, so their serialized form is fixed except for the numbers: each
encoder builds the bytes once and packs the numbers in place (`struct.pack_into`), and the
node publishes the bytes (`Publisher.publish(bytes)` skips conversion and serialization).

Format: the OMG CDR encoding that Fast DDS gives ROS 2 types (XCDR1, little-endian): a 4-byte
encapsulation header 00 01 00 00, then the fields in order, each primitive aligned to its size
relative to the end of the header; strings are a uint32 length that counts a terminating NUL;
sequences are a uint32 count followed by the elements; fixed arrays have no count. The tests
check every encoder against rclpy's own `deserialize_message` and the decoders against
`serialize_message`.

Plain Python (struct only): no rclpy import here.
"""
from __future__ import annotations

import math
import struct
from typing import Sequence

from nabi_model.errors import NabiError

CDR_LE_HEADER = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


class CdrError(NabiError, ValueError):
    """Bytes that are not a well-formed little-endian CDR message of the expected type."""


def split_stamp(t_s: float) -> tuple[int, int]:
    """Seconds -> (sec, nanosec) of builtin_interfaces/Time (zero for a non-finite time); the
    same rounding as nabi_ros.stamp_msg."""
    if not math.isfinite(t_s):
        return 0, 0
    sec = math.floor(t_s)
    return sec, min(int(round((t_s - sec) * 1e9)), 999_999_999)


class _Layout:
    """Builds a message's bytes field by field; `slot` reserves room for numbers packed later
    and returns where they go."""

    def __init__(self):
        self.buf = bytearray(CDR_LE_HEADER)

    def _align(self, size: int) -> None:
        self.buf += bytes(-(len(self.buf) - len(CDR_LE_HEADER)) % size)

    def u32(self, value: int) -> None:
        self._align(4)
        self.buf += _U32.pack(value)

    def string(self, text: str) -> None:
        raw = text.encode("utf-8") + b"\0"
        self.u32(len(raw))
        self.buf += raw

    def strings(self, texts: Sequence[str]) -> None:
        self.u32(len(texts))
        for text in texts:
            self.string(text)

    def slot(self, fmt: str, align: int) -> int:
        """Reserve struct format `fmt` (no byte-order prefix) aligned to `align` bytes."""
        size = struct.calcsize("<" + fmt)
        if size:
            self._align(align)
        offset = len(self.buf)
        self.buf += bytes(size)
        return offset

    def header(self, frame_id: str) -> int:
        """std_msgs/Header: the stamp's offset; frame_id fixed."""
        offset = self.slot("iI", 4)
        self.string(frame_id)
        return offset

    def f64_sequence(self, n: int) -> int:
        self.u32(n)
        return self.slot(f"{n}d", 8)


class _Encoder:
    def _finish(self, layout: _Layout) -> None:
        self._buf = layout.buf
        self.size_bytes = len(layout.buf)

    def _stamp(self, stamp: tuple[int, int]) -> None:
        _STAMP.pack_into(self._buf, self._stamp_at, *stamp)


class ClockEncoder(_Encoder):
    """rosgraph_msgs/Clock."""

    def __init__(self):
        layout = _Layout()
        self._stamp_at = layout.slot("iI", 4)
        self._finish(layout)

    def encode(self, stamp: tuple[int, int]) -> bytes:
        self._stamp(stamp)
        return bytes(self._buf)


class _JointVectorsEncoder(_Encoder):
    """Header, fixed joint names, a uint8 sequence if `with_modes`, then `columns` float64
    sequences of one value per joint (JointState, JointCommand)."""

    def __init__(self, names: Sequence[str], frame_id: str, columns: int, with_modes: bool):
        n = len(names)
        layout = _Layout()
        self._stamp_at = layout.header(frame_id)
        layout.strings(names)
        if with_modes:
            layout.u32(n)
            self._mode_at = layout.slot(f"{n}B", 1)
            self._modes = struct.Struct(f"<{n}B")
        self._at = [layout.f64_sequence(n) for _ in range(columns)]
        self._vector = struct.Struct(f"<{n}d")
        self._finish(layout)

    def _pack(self, stamp: tuple[int, int], columns) -> bytes:
        buf, pack = self._buf, self._vector.pack_into
        self._stamp(stamp)
        for at, column in zip(self._at, columns):
            pack(buf, at, *column)
        return bytes(buf)


class JointStateEncoder(_JointVectorsEncoder):
    """sensor_msgs/JointState with fixed joint names: position, velocity, effort per joint."""

    def __init__(self, names: Sequence[str], frame_id: str = ""):
        super().__init__(names, frame_id, columns=3, with_modes=False)

    def encode(self, stamp: tuple[int, int], position: Sequence[float], velocity: Sequence[float],
               effort: Sequence[float]) -> bytes:
        return self._pack(stamp, (position, velocity, effort))


class OdometryEncoder(_Encoder):
    """nav_msgs/Odometry with fixed frames; covariances (row-major 6x6) zero unless given."""

    def __init__(self, frame_id: str, child_frame_id: str):
        layout = _Layout()
        self._stamp_at = layout.header(frame_id)
        layout.string(child_frame_id)
        self._pose_at = layout.slot("7d36d", 8)    # Point, Quaternion (x y z w), covariance
        self._twist_at = layout.slot("6d36d", 8)   # linear, angular, covariance
        self._pose = struct.Struct("<7d")
        self._twist = struct.Struct("<6d")
        self._covariance = struct.Struct("<36d")
        self._finish(layout)

    def encode(self, stamp: tuple[int, int], position_m: Sequence[float],
               orientation_xyzw: Sequence[float], linear_m_s: Sequence[float],
               angular_rad_s: Sequence[float], pose_covariance: Sequence[float] | None = None,
               twist_covariance: Sequence[float] | None = None) -> bytes:
        buf = self._buf
        self._stamp(stamp)
        self._pose.pack_into(buf, self._pose_at, *position_m, *orientation_xyzw)
        self._twist.pack_into(buf, self._twist_at, *linear_m_s, *angular_rad_s)
        if pose_covariance is not None:
            self._covariance.pack_into(buf, self._pose_at + 7 * 8, *pose_covariance)
        if twist_covariance is not None:
            self._covariance.pack_into(buf, self._twist_at + 6 * 8, *twist_covariance)
        return bytes(buf)


class TransformsEncoder(_Encoder):
    """tf2_msgs/TFMessage of a fixed list of (parent frame, child frame) pairs: per transform a
    stamp, a translation (m) and a rotation quaternion (x, y, z, w) that carries child-frame
    coordinates into the parent frame."""

    def __init__(self, frames: Sequence[tuple[str, str]]):
        layout = _Layout()
        layout.u32(len(frames))
        self._stamps_at, self._poses_at = [], []
        for parent, child in frames:
            self._stamps_at.append(layout.header(parent))
            layout.string(child)
            self._poses_at.append(layout.slot("7d", 8))   # Vector3, Quaternion
        self._pose = struct.Struct("<7d")
        self.frames = tuple(frames)
        self._finish(layout)

    def encode(self, stamps: Sequence[tuple[int, int]], translations_m: Sequence[Sequence[float]],
               rotations_xyzw: Sequence[Sequence[float]]) -> bytes:
        """stamps, translations_m, rotations_xyzw: one (sec, nanosec), one (3,) and one (4,) per
        frame pair, in order."""
        buf, pack, stamp_pack = self._buf, self._pose.pack_into, _STAMP.pack_into
        for stamp_at, pose_at, stamp, t, r in zip(self._stamps_at, self._poses_at, stamps,
                                                  translations_m, rotations_xyzw):
            stamp_pack(buf, stamp_at, *stamp)
            pack(buf, pose_at, *t, *r)
        return bytes(buf)


class ImuEncoder(_Encoder):
    """sensor_msgs/Imu with a fixed frame: orientation, rates, accelerations and their
    covariances (row-major 3x3)."""

    def __init__(self, frame_id: str):
        layout = _Layout()
        self._stamp_at = layout.header(frame_id)
        self._body_at = layout.slot("4d9d3d9d3d9d", 8)
        self._body = struct.Struct("<4d9d3d9d3d9d")
        self._finish(layout)

    def encode(self, stamp: tuple[int, int], orientation_xyzw: Sequence[float],
               orientation_covariance: Sequence[float], angular_velocity_rad_s: Sequence[float],
               angular_velocity_covariance: Sequence[float],
               linear_acceleration_m_s2: Sequence[float],
               linear_acceleration_covariance: Sequence[float]) -> bytes:
        buf = self._buf
        self._stamp(stamp)
        self._body.pack_into(buf, self._body_at, *orientation_xyzw, *orientation_covariance,
                             *angular_velocity_rad_s, *angular_velocity_covariance,
                             *linear_acceleration_m_s2, *linear_acceleration_covariance)
        return bytes(buf)


class FootContactEncoder(_Encoder):
    """nabi_msgs/FootContact with fixed foot names and source."""

    def __init__(self, names: Sequence[str], source: str, frame_id: str = ""):
        n = len(names)
        layout = _Layout()
        self._stamp_at = layout.header(frame_id)
        layout.strings(names)
        layout.u32(n)
        self._contact_at = layout.slot(f"{n}?", 1)
        self._probability_at = layout.f64_sequence(n)
        self._force_at = layout.f64_sequence(n)
        layout.string(source)
        self._flags = struct.Struct(f"<{n}?")
        self._vector = struct.Struct(f"<{n}d")
        self._finish(layout)

    def encode(self, stamp: tuple[int, int], in_contact: Sequence[bool],
               probability: Sequence[float], normal_force_n: Sequence[float]) -> bytes:
        buf = self._buf
        self._stamp(stamp)
        self._flags.pack_into(buf, self._contact_at, *in_contact)
        self._vector.pack_into(buf, self._probability_at, *probability)
        self._vector.pack_into(buf, self._force_at, *normal_force_n)
        return bytes(buf)


class JointCommandEncoder(_JointVectorsEncoder):
    """nabi_msgs/JointCommand with fixed joint names (every joint, every period)."""

    def __init__(self, names: Sequence[str], frame_id: str = ""):
        super().__init__(names, frame_id, columns=5, with_modes=True)

    def encode(self, stamp: tuple[int, int], mode: Sequence[int], position_rad: Sequence[float],
               velocity_rad_s: Sequence[float], effort_nm: Sequence[float],
               kp_nm_per_rad: Sequence[float], kd_nm_s_per_rad: Sequence[float]) -> bytes:
        self._modes.pack_into(self._buf, self._mode_at, *mode)
        return self._pack(stamp, (position_rad, velocity_rad_s, effort_nm, kp_nm_per_rad,
                                  kd_nm_s_per_rad))


class CdrWriter:
    """One message's bytes field by field, for messages whose strings and lengths change from one
    message to the next (diagnostics, statuses); the encoders above pack numbers into bytes built
    once. Alignment counts from the end of the encapsulation header."""

    __slots__ = ("_parts", "_at")
    _F64 = struct.Struct("<d")

    def __init__(self):
        self._parts = [CDR_LE_HEADER]
        self._at = 0

    def _pad(self, align: int) -> None:
        pad = -self._at % align
        if pad:
            self._parts.append(b"\0" * pad)
            self._at += pad

    def _put(self, raw: bytes) -> None:
        self._parts.append(raw)
        self._at += len(raw)

    def stamp(self, stamp: tuple[int, int]) -> None:
        self._pad(4)
        self._put(_STAMP.pack(*stamp))

    def header(self, stamp: tuple[int, int], frame_id: str = "") -> None:
        self.stamp(stamp)
        self.string(frame_id)

    def u32(self, value: int) -> None:
        self._pad(4)
        self._put(_U32.pack(value))

    def octet(self, value) -> None:
        """A byte: an int 0-255, or one byte (rclpy's byte fields, DiagnosticStatus.OK ...)."""
        if isinstance(value, (bytes, bytearray)) and len(value) == 1:
            value = value[0]
        if not (isinstance(value, int) and 0 <= value <= 255):
            raise CdrError(f"{value!r} is not a byte")
        self._put(bytes((value,)))

    def boolean(self, value: bool) -> None:
        self._put(b"\x01" if value else b"\x00")

    def f64(self, value: float) -> None:
        self._pad(8)
        self._put(self._F64.pack(value))

    def string(self, text: str) -> None:
        raw = text.encode("utf-8")
        self.u32(len(raw) + 1)
        self._put(raw + b"\0")

    def strings(self, texts: Sequence[str]) -> None:
        self.u32(len(texts))
        for text in texts:
            self.string(text)

    def booleans(self, values: Sequence[bool]) -> None:
        self.u32(len(values))
        self._put(bytes(1 if v else 0 for v in values))

    def octets(self, values: Sequence[int]) -> None:
        self.u32(len(values))
        self._put(bytes(values))

    def u32s(self, values: Sequence[int]) -> None:
        n = len(values)
        self.u32(n)
        if n:
            self._put(struct.pack(f"<{n}I", *values))

    def f64s(self, values: Sequence[float]) -> None:
        n = len(values)
        self.u32(n)
        if n:
            self._pad(8)
            self._put(struct.pack(f"<{n}d", *values))

    def bytes(self) -> bytes:
        return b"".join(self._parts)


def encode_diagnostic_array(stamp: tuple[int, int],
                            statuses: Sequence[tuple[int, str, str, str, Sequence[tuple[str, object]]]],
                            frame_id: str = "") -> bytes:
    """diagnostic_msgs/DiagnosticArray from (level, name, message, hardware_id, values) per
    status, the level an int or one byte (DiagnosticStatus.OK etc.), values as (key, value)
    pairs (the value str()'d, None as ""). The loops publish their diagnostics from the time
    between two periods; built by rclpy (a DiagnosticStatus and a KeyValue object per value,
    then the conversion) a controller's took 0.4 ms of a 1 ms period on an idle machine and 1 ms
    in the running graph, once a second: an overrun each time."""
    w = CdrWriter()
    w.header(stamp, frame_id)
    w.u32(len(statuses))
    for level, name, message, hardware_id, values in statuses:
        try:
            w.octet(level)
        except CdrError as exc:
            raise CdrError(f"diagnostic level {level!r} is not a byte") from exc
        w.string(name)
        w.string(message)
        w.string(hardware_id)
        values = list(values)
        w.u32(len(values))
        for key, value in values:
            w.string(key)
            w.string("" if value is None else str(value))
    return w.bytes()


def encode_estimator_status(stamp: tuple[int, int], estimator: str, healthy: bool, reset_count: int,
                            last_reset_reason: str, foot_name: Sequence[str],
                            foot_in_contact: Sequence[bool], innovation_norm_m: Sequence[float],
                            nis: Sequence[float], position_std_m: float, velocity_std_m_s: float,
                            step_time_us: float, health_reason: str = "", mean_nis_per_dof: float = 0.0,
                            ground_innovation_m: Sequence[float] = (), ground_rejected_count: int = 0,
                            frame_id: str = "") -> bytes:
    """nabi_msgs/EstimatorStatus (50 Hz from the estimator's loop; built by rclpy it took 0.4 ms)."""
    w = CdrWriter()
    w.header(stamp, frame_id)
    w.string(estimator)
    w.boolean(healthy)
    w.string(health_reason)
    w.u32(reset_count)
    w.string(last_reset_reason)
    w.f64(mean_nis_per_dof)
    w.f64s(ground_innovation_m)
    w.u32(ground_rejected_count)
    w.strings(foot_name)
    w.booleans(foot_in_contact)
    w.f64s(innovation_norm_m)
    w.f64s(nis)
    w.f64(position_std_m)
    w.f64(velocity_std_m_s)
    w.f64(step_time_us)
    return w.bytes()


def encode_actuator_status(stamp: tuple[int, int], names: Sequence[str], torque_enable: Sequence[int],
                           mode: Sequence[int], current_a: Sequence[float], torque_nm: Sequence[float],
                           bus_voltage_v: Sequence[float], winding_temperature_c: Sequence[float],
                           powerstage_temperature_c: Sequence[float], ic_temperature_c: Sequence[float],
                           error_bits: Sequence[int], warning_bits: Sequence[int],
                           frame_id: str = "") -> bytes:
    """nabi_msgs/ActuatorStatus (100 Hz from the simulator's step; built by rclpy it was most of
    the steps that overran with the diagnostics beside it)."""
    w = CdrWriter()
    w.header(stamp, frame_id)
    w.strings(names)
    w.octets(torque_enable)
    w.octets(mode)
    for column in (current_a, torque_nm, bus_voltage_v, winding_temperature_c,
                   powerstage_temperature_c, ic_temperature_c):
        w.f64s(column)
    w.u32s(error_bits)
    w.u32s(warning_bits)
    return w.bytes()


def encode_gait_state(stamp: tuple[int, int], gait: str, phase: str, last_event: str,
                      last_event_stamp: tuple[int, int], event_count: int,
                      cmd_vel_linear: Sequence[float], cmd_vel_angular: Sequence[float],
                      fault: bool, fault_reason: str, frame_id: str = "", yaw_rate_rad_s: float = 0.0,
                      hop_yaw_rate_rad_s: float = math.nan) -> bytes:
    """nabi_msgs/GaitState (from the controller's tick, on every change of phase or event)."""
    w = CdrWriter()
    w.header(stamp, frame_id)
    w.string(gait)
    w.string(phase)
    w.string(last_event)
    w.stamp(last_event_stamp)
    w.u32(event_count)
    for value in (*cmd_vel_linear, *cmd_vel_angular):
        w.f64(value)
    w.boolean(fault)
    w.string(fault_reason)
    w.f64(yaw_rate_rad_s)
    w.f64(hop_yaw_rate_rad_s)
    return w.bytes()
