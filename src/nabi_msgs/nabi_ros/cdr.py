"""CDR encoding of the messages a robot-side node sends every control period, and decoding of
the joint command, without rclpy's per-message conversion.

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
check every encoder against rclpy's own `deserialize_message` and the decoder against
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


class JointStateEncoder(_Encoder):
    """sensor_msgs/JointState with fixed joint names: position, velocity, effort per joint."""

    def __init__(self, names: Sequence[str], frame_id: str = ""):
        n = len(names)
        layout = _Layout()
        self._stamp_at = layout.header(frame_id)
        layout.strings(names)
        self._at = [layout.f64_sequence(n) for _ in range(3)]
        self._vector = struct.Struct(f"<{n}d")
        self._finish(layout)

    def encode(self, stamp: tuple[int, int], position: Sequence[float], velocity: Sequence[float],
               effort: Sequence[float]) -> bytes:
        buf, pack, (at_q, at_qd, at_tau) = self._buf, self._vector.pack_into, self._at
        _STAMP.pack_into(buf, self._stamp_at, *stamp)
        pack(buf, at_q, *position)
        pack(buf, at_qd, *velocity)
        pack(buf, at_tau, *effort)
        return bytes(buf)


class OdometryEncoder(_Encoder):
    """nav_msgs/Odometry with fixed frames; the covariances stay zero (the simulator's truth is
    exact)."""

    def __init__(self, frame_id: str, child_frame_id: str):
        layout = _Layout()
        self._stamp_at = layout.header(frame_id)
        layout.string(child_frame_id)
        self._pose_at = layout.slot("7d36d", 8)    # Point, Quaternion (x y z w), covariance
        self._twist_at = layout.slot("6d36d", 8)   # linear, angular, covariance
        self._pose = struct.Struct("<7d")
        self._twist = struct.Struct("<6d")
        self._finish(layout)

    def encode(self, stamp: tuple[int, int], position_m: Sequence[float],
               orientation_xyzw: Sequence[float], linear_m_s: Sequence[float],
               angular_rad_s: Sequence[float]) -> bytes:
        buf = self._buf
        _STAMP.pack_into(buf, self._stamp_at, *stamp)
        self._pose.pack_into(buf, self._pose_at, *position_m, *orientation_xyzw)
        self._twist.pack_into(buf, self._twist_at, *linear_m_s, *angular_rad_s)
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
        _STAMP.pack_into(buf, self._stamp_at, *stamp)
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
        _STAMP.pack_into(buf, self._stamp_at, *stamp)
        self._flags.pack_into(buf, self._contact_at, *in_contact)
        self._vector.pack_into(buf, self._probability_at, *probability)
        self._vector.pack_into(buf, self._force_at, *normal_force_n)
        return bytes(buf)


def decode_joint_command(data: bytes) -> tuple:
    """nabi_msgs/JointCommand bytes -> ((sec, nanosec), name, mode, position_rad,
    velocity_rad_s, effort_nm, kp_nm_per_rad, kd_nm_s_per_rad): name a tuple of str, mode a
    list of int, the rest tuples of float.

    Raises CdrError on anything else: another encapsulation (only little-endian CDR is read;
    callers may fall back to rclpy's deserializer), truncated bytes, a count larger than the
    bytes that follow, a string without its NUL or not UTF-8. Lengths are not checked against
    each other here: that is the command validation's job.
    """
    if data[:2] != CDR_LE_HEADER[:2]:
        raise CdrError(f"joint command: encapsulation {bytes(data[:2]).hex()} is not "
                       f"little-endian CDR (00 01)")
    end = len(data)
    unpack_u32 = _U32.unpack_from
    try:
        stamp = _STAMP.unpack_from(data, 4)
        body = 12                                     # offsets below are absolute; body at 4
        (length,) = unpack_u32(data, body)           # header.frame_id
        at = body + 4 + length
        at += -(at - 4) % 4
        (count,) = unpack_u32(data, at)
        at += 4
        if count > (end - at) // 5:                   # a name takes at least 4 + 1 bytes
            raise CdrError(f"joint command: {count} names in {end - at} bytes")
        names = []
        for _ in range(count):
            at += -(at - 4) % 4
            (length,) = unpack_u32(data, at)
            at += 4
            if length == 0 or at + length > end or data[at + length - 1] != 0:
                raise CdrError("joint command: malformed joint name")
            names.append(data[at:at + length - 1].decode("utf-8"))
            at += length
        at += -(at - 4) % 4
        (count,) = unpack_u32(data, at)
        at += 4
        if at + count > end:
            raise CdrError(f"joint command: {count} modes in {end - at} bytes")
        mode = list(data[at:at + count])
        at += count
        columns = []
        for _ in range(5):
            at += -(at - 4) % 4
            (count,) = unpack_u32(data, at)
            at += 4
            if count:
                at += -(at - 4) % 8
                if count > (end - at) // 8:
                    raise CdrError(f"joint command: {count} values in {end - at} bytes")
                columns.append(struct.unpack_from(f"<{count}d", data, at))
                at += 8 * count
            else:
                columns.append(())
    except struct.error as exc:
        raise CdrError(f"joint command: truncated ({end} bytes): {exc}") from None
    except UnicodeDecodeError as exc:
        raise CdrError(f"joint command: joint name is not UTF-8: {exc}") from None
    return (stamp, tuple(names), mode, *columns)
