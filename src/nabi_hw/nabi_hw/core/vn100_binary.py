"""VN-100 binary output: groups, the field table, and packet layouts (protocols.md, "VectorNav
VN-100"; VN-100 user manual). No I/O.

Binary output packet::

    FA | groups | one uint16 LE field mask per group set | payload (LE) | CRC16 (big-endian)

with the payload holding the selected fields, groups in bit order and fields in bit order within
a group; the CRC is :func:`~nabi_hw.core.vn100_checksums.crc16_xmodem` over every byte after
the sync.

Which fields exist and how long they are is data (:data:`COMMON_GROUP_FIELDS`, a
:class:`BinaryFieldTable`); a packet layout (struct format, payload length) is computed once per
(groups, masks) combination and cached in the parser.
"""
from __future__ import annotations

import enum
import struct
from dataclasses import dataclass
from typing import Iterable, Sequence

from .vn100_checksums import crc16_xmodem

SYNC = 0xFA


class Group(enum.IntFlag):
    """Bits of the binary groups byte."""

    COMMON = 0x01
    TIME = 0x02
    IMU = 0x04
    GPS = 0x08
    ATTITUDE = 0x10
    INS = 0x20
    GPS2 = 0x40
    EXTENSION = 0x80


@dataclass(frozen=True)
class BinaryField:
    """One field of a binary output group.

    Attributes:
        group: the group bit (a :class:`Group` value).
        bit: the field's bit within the group's mask.
        name: VectorNav's name (``"Quaternion"``).
        fmt: struct codes of the payload, little-endian (``"4f"``).
        parts: how the values map onto :class:`Vn100Sample` attributes:
            ``(attribute, count)`` pairs; count 1 stores a scalar, more a tuple.
        unit: units, for humans.
    """

    group: int
    bit: int
    name: str
    fmt: str
    parts: tuple[tuple[str, int], ...]
    unit: str = ""

    @property
    def size(self) -> int:
        return struct.calcsize("<" + self.fmt)

    @property
    def count(self) -> int:
        return sum(c for _, c in self.parts)


def _common(bit, name, fmt, parts, unit=""):
    return BinaryField(Group.COMMON, bit, name, fmt, parts, unit)


COMMON_GROUP_FIELDS: tuple[BinaryField, ...] = (
    _common(0, "TimeStartup", "Q", (("time_startup_ns", 1),), "ns"),
    _common(1, "TimeGps", "Q", (("time_gps_ns", 1),), "ns"),
    _common(2, "TimeSyncIn", "Q", (("time_syncin_ns", 1),), "ns"),
    _common(3, "YawPitchRoll", "3f", (("ypr_deg", 3),), "deg"),
    _common(4, "Quaternion", "4f", (("quaternion_xyzw", 4),), "x, y, z, w (scalar last)"),
    _common(5, "AngularRate", "3f", (("angular_rate_rad_per_s", 3),), "rad/s"),
    _common(6, "Position", "3d", (("position", 3),), "LLA / ECEF"),
    _common(7, "Velocity", "3f", (("velocity_m_per_s", 3),), "m/s"),
    _common(8, "Accel", "3f", (("accel_m_per_s2", 3),), "m/s^2"),
    _common(9, "Imu", "6f", (("imu_accel_m_per_s2", 3), ("imu_gyro_rad_per_s", 3)),
            "uncompensated accel m/s^2 then gyro rad/s"),
    _common(10, "MagPres", "5f", (("mag_gauss", 3), ("temperature_c", 1), ("pressure_kpa", 1)),
            "G, C, kPa"),
    _common(11, "DeltaTheta", "7f",
            (("delta_time_s", 1), ("delta_theta_deg", 3), ("delta_velocity_m_per_s", 3)),
            "s, deg, m/s"),
    _common(12, "InsStatus", "H", (("ins_status", 1),)),
    _common(13, "SyncInCnt", "I", (("sync_in_count", 1),)),
    _common(14, "TimeGpsPps", "Q", (("time_gps_pps_ns", 1),), "ns"),
)
"""Common group (protocols.md): bit, name, size. Sizes: 8 8 8 12 16 12 24 12 12 24 20 28 2 4 8."""


@dataclass(slots=True)
class Vn100Sample:
    """One binary output packet, in the device's frames (orientation NED/FRD, vectors FRD).

    Fields absent from the configured output are None. ``host_time_ns`` is filled by the
    driver: the sample's sensor time mapped onto the host clock (or the receive time when the
    packet carries no TimeStartup).
    """

    time_startup_ns: int | None = None
    time_gps_ns: int | None = None
    time_syncin_ns: int | None = None
    ypr_deg: tuple | None = None
    quaternion_xyzw: tuple | None = None
    angular_rate_rad_per_s: tuple | None = None
    position: tuple | None = None
    velocity_m_per_s: tuple | None = None
    accel_m_per_s2: tuple | None = None
    imu_accel_m_per_s2: tuple | None = None
    imu_gyro_rad_per_s: tuple | None = None
    mag_gauss: tuple | None = None
    temperature_c: float | None = None
    pressure_kpa: float | None = None
    delta_time_s: float | None = None
    delta_theta_deg: tuple | None = None
    delta_velocity_m_per_s: tuple | None = None
    ins_status: int | None = None
    sync_in_count: int | None = None
    time_gps_pps_ns: int | None = None
    host_time_ns: int | None = None


class BinaryFieldTable:
    """The binary fields a parser knows, by (group, bit) and by name."""

    def __init__(self, fields: Iterable[BinaryField] = COMMON_GROUP_FIELDS):
        self._by_key: dict[tuple[int, int], BinaryField] = {}
        self._by_name: dict[str, BinaryField] = {}
        for f in fields:
            if (int(f.group), f.bit) in self._by_key or f.name in self._by_name:
                raise ValueError(f"duplicate binary field {f.name}")
            if not 0 <= f.bit <= 14:
                raise ValueError(f"field {f.name}: bit {f.bit} not in 0..14 (15 is extension)")
            self._by_key[(int(f.group), f.bit)] = f
            self._by_name[f.name] = f
        self.groups = 0
        for g, _ in self._by_key:
            self.groups |= g

    def by_name(self, name: str) -> BinaryField:
        try:
            return self._by_name[name]
        except KeyError:
            raise ValueError(f"unknown VN-100 binary field {name!r}; known: "
                             f"{', '.join(self._by_name)}") from None

    def get(self, group: int, bit: int) -> BinaryField | None:
        return self._by_key.get((group, bit))

    def masks_for(self, names: Sequence[str]) -> tuple[int, tuple[int, ...]]:
        """``(groups byte, masks in group order)`` selecting the named fields."""
        if not names:
            raise ValueError("no binary output fields selected")
        per_group: dict[int, int] = {}
        for n in names:
            f = self.by_name(n)
            per_group[int(f.group)] = per_group.get(int(f.group), 0) | (1 << f.bit)
        groups = 0
        for g in per_group:
            groups |= g
        return groups, tuple(per_group[g] for g in sorted(per_group))


class BinaryLayout:
    """Precomputed layout of packets with one (groups, masks) combination."""

    def __init__(self, groups: int, masks: Sequence[int], table: BinaryFieldTable):
        self.groups = groups
        self.masks = tuple(masks)
        fields: list[BinaryField] = []
        group_bits = [1 << b for b in range(7) if groups & (1 << b)]
        if len(group_bits) != len(self.masks):
            raise ValueError(f"groups 0x{groups:02X} need {len(group_bits)} masks, "
                             f"got {len(self.masks)}")
        for g, mask in zip(group_bits, self.masks):
            for bit in range(16):
                if mask & (1 << bit):
                    f = table.get(g, bit)
                    if f is None:
                        raise ValueError(f"no field at group 0x{g:02X} bit {bit}")
                    fields.append(f)
        self.fields = tuple(fields)
        self.header_length = 2 + 2 * len(self.masks)
        self._payload = struct.Struct("<" + "".join(f.fmt for f in fields))
        self.payload_length = self._payload.size
        self.length = self.header_length + self.payload_length + 2
        parts = []
        index = 0
        for f in fields:
            for attr, count in f.parts:
                parts.append((attr, index, count))
                index += count
        self._parts = tuple(parts)
        self._header = bytes((SYNC, groups)) + b"".join(struct.pack("<H", m) for m in self.masks)

    def parse(self, data: bytes, offset: int = 0) -> Vn100Sample:
        """Decode the payload of a packet (already CRC-checked) starting at ``offset``."""
        v = self._payload.unpack_from(data, offset + self.header_length)
        sample = Vn100Sample()
        for attr, i, c in self._parts:
            setattr(sample, attr, v[i] if c == 1 else v[i:i + c])
        return sample

    def encode(self, values: dict[str, object]) -> bytes:
        """A complete packet from attribute values (emulators and tests)."""
        flat = []
        for f in self.fields:
            for attr, count in f.parts:
                val = values.get(attr, 0 if count == 1 else (0,) * count)
                flat.extend([val] if count == 1 else list(val))
        body = self._header + self._payload.pack(*flat)
        return body + struct.pack(">H", crc16_xmodem(body[1:]))
