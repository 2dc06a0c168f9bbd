"""VectorNav VN-100 serial protocol: binary output, ASCII commands, frames. No I/O.

Facts from protocols.md ("VectorNav VN-100"; VN-100 user manual).

Binary output packet::

    FA | groups | one uint16 LE field mask per group set | payload (LE) | CRC16 (big-endian)

with the payload holding the selected fields, groups in bit order and fields in bit order within
a group. The CRC is CRC-16/XMODEM (poly 0x1021, init 0, no reflection) over every byte after
the sync, so running it over a whole packet including its CRC gives 0 -- the check used here.
``binascii.crc_hqx`` is exactly this CRC in C; :func:`crc16_xmodem_reference` is the
table-driven version it is tested against.

Which fields exist and how long they are is data (:data:`COMMON_GROUP_FIELDS`, a
:class:`BinaryFieldTable`); a packet layout (struct format, payload length) is computed once per
(groups, masks) combination and cached in the parser.

ASCII: ``$VN<CMD>,fields*CS\\r\\n`` with CS the XOR of the bytes strictly between ``$`` and ``*``
as two hex digits (``*XX`` skips the check; a four-digit CRC16 form also exists).

Rates: binary output rate = 800 Hz / rate divisor (not 1000 Hz: the mistake behind "rates below
the setting" in other drivers). A serial byte costs 10 bits (8N1), so a packet of L bytes at
f Hz needs ``10 L f`` baud; :func:`minimum_baud` picks the smallest standard rate that leaves
head-room for command replies and refuses when none does.

Frames: the device reports orientation of its body frame FRD (x forward, y right, z down) in
NED (north, east, down). ROS (REP-103) wants FLU in ENU::

    q_ENU_FLU = q_ENU_NED (x) q_NED_FRD (x) q_FRD_FLU
    q_ENU_NED = 180 deg about (1, 1, 0)/sqrt(2)   (x_E = y_N, y_E = x_N, z_E = -z_N)
    q_FRD_FLU = 180 deg about x                   (v_FRD = (x, -y, -z) of v_FLU)

and body vectors (angular rate, acceleration) map FRD -> FLU as ``(x, -y, -z)``.
"""
from __future__ import annotations

import binascii
import enum
import functools
import math
import re
import struct
from dataclasses import dataclass, field
from typing import Iterable, Sequence, Union

import numpy as np

from nabi_model.errors import NabiError

SYNC = 0xFA
IMU_RATE_BASE_HZ = 800
"""Binary output rate = IMU_RATE_BASE_HZ / divisor (protocols.md)."""
STANDARD_BAUDS = (9600, 19200, 38400, 57600, 115200, 128000, 230400, 460800, 921600)
FACTORY_BAUD = 115200
BITS_PER_BYTE = 10
"""8 data bits + start + stop."""
DEFAULT_MAX_LINK_UTILISATION = 0.85
"""Fraction of the baud rate binary output may use; the rest is for command replies."""
MAX_ASCII_LENGTH = 256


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


class Register(enum.IntEnum):
    """Registers we use (protocols.md, "ASCII protocol")."""

    MODEL = 1
    SERIAL_NUMBER = 3
    FIRMWARE = 4
    BAUD_RATE = 5
    ASYNC_ASCII_TYPE = 6
    ASYNC_ASCII_FREQUENCY = 7
    BINARY_OUTPUT_1 = 75
    BINARY_OUTPUT_2 = 76
    BINARY_OUTPUT_3 = 77


class Vn100ErrorCode(enum.IntEnum):
    """Codes of ``$VNERR,<hex>``."""

    HARD_FAULT = 1
    SERIAL_BUFFER_OVERFLOW = 2
    INVALID_CHECKSUM = 3
    INVALID_COMMAND = 4
    NOT_ENOUGH_PARAMETERS = 5
    TOO_MANY_PARAMETERS = 6
    INVALID_PARAMETER = 7
    INVALID_REGISTER = 8
    UNAUTHORIZED_ACCESS = 9
    WATCHDOG_RESET = 10
    OUTPUT_BUFFER_OVERFLOW = 11
    INSUFFICIENT_BAUD_RATE = 12
    ERROR_BUFFER_OVERFLOW = 255


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------

def _hex(data: bytes, limit: int = 48) -> str:
    text = data[:limit].hex(" ")
    return text + (f" ... ({len(data)} bytes)" if len(data) > limit else "")


class Vn100Error(NabiError):
    """Base of every error about the VN-100."""


class Vn100ProtocolError(Vn100Error):
    """Bytes that are not a valid binary packet or ASCII message; ``data`` holds them."""

    kind = "protocol"

    def __init__(self, message: str, data: bytes = b""):
        self.data = bytes(data)
        super().__init__(f"{message} [{_hex(self.data)}]" if self.data else message)


class Vn100CrcError(Vn100ProtocolError):
    kind = "crc"


class Vn100ChecksumError(Vn100ProtocolError):
    """ASCII message with a wrong XOR checksum or CRC."""

    kind = "checksum"


class Vn100FormatError(Vn100ProtocolError):
    """ASCII message that is not ``$VNxxx,...*CS``, or a reply with unexpected fields."""

    kind = "format"


class Vn100TruncatedError(Vn100ProtocolError):
    kind = "truncated"


class Vn100GarbageError(Vn100ProtocolError):
    kind = "garbage"


class Vn100DeviceError(Vn100Error):
    """The sensor answered ``$VNERR``. ``code`` is a :class:`Vn100ErrorCode` (or int)."""

    kind = "device"

    def __init__(self, code: int, data: bytes = b""):
        try:
            self.code: int = Vn100ErrorCode(code)
            name = self.code.name
        except ValueError:
            self.code = code
            name = "UNKNOWN"
        self.data = bytes(data)
        text = self.data.decode("ascii", "replace").strip()
        super().__init__(f"VN-100 error {code} ({name}) [{text}]")


class Vn100TimeoutError(Vn100Error):
    """No reply to a command within the timeout."""


class InsufficientBaudError(Vn100Error, ValueError):
    """The binary output does not fit the baud rate."""

    def __init__(self, message: str, required_bps: float, baud: int | None):
        self.required_bps = required_bps
        self.baud = baud
        super().__init__(message)


# --------------------------------------------------------------------------------------------
# CRC and checksums
# --------------------------------------------------------------------------------------------

@functools.cache
def crc16_xmodem_table() -> tuple[int, ...]:
    """The 256-entry table of CRC-16/XMODEM (poly 0x1021, MSB first), built on first use."""
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


def crc16_xmodem_reference(data: bytes, crc: int = 0) -> int:
    """Table-driven CRC-16/XMODEM; the reference :func:`crc16_xmodem` is tested against."""
    table = crc16_xmodem_table()
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
    return crc


def crc16_xmodem(data: bytes, crc: int = 0) -> int:
    """CRC-16/XMODEM at C speed (``binascii.crc_hqx`` is this CRC)."""
    return binascii.crc_hqx(data, crc)


def ascii_checksum(body: bytes) -> int:
    """XOR of the bytes strictly between ``$`` and ``*``."""
    cs = 0
    for b in body:
        cs ^= b
    return cs


# --------------------------------------------------------------------------------------------
# Binary output: field table and layouts
# --------------------------------------------------------------------------------------------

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

DEFAULT_OUTPUT_FIELDS = ("TimeStartup", "Quaternion", "AngularRate", "Accel")
"""What NABi-2 configures: sensor time for stamping, orientation, rate and acceleration."""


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


@dataclass(frozen=True)
class BinaryOutputConfig:
    """What binary output register 75 (or 76/77) is set to.

    Args:
        fields: VectorNav field names, e.g. :data:`DEFAULT_OUTPUT_FIELDS`.
        rate_hz: output rate; 800 Hz / rate_hz must be an integer (400 and 800 Hz are).
        serial_port: 1, 2 or 3 (both); 0 turns the output off.
        register: 75, 76 or 77.
    """

    fields: tuple[str, ...] = DEFAULT_OUTPUT_FIELDS
    rate_hz: float = 400.0
    serial_port: int = 1
    register: int = Register.BINARY_OUTPUT_1
    table: BinaryFieldTable = field(default_factory=BinaryFieldTable, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "fields", tuple(self.fields))
        rate_divisor(self.rate_hz)
        if self.serial_port not in (0, 1, 2, 3):
            raise ValueError(f"serial_port {self.serial_port} not in 0..3")
        if self.register not in (75, 76, 77):
            raise ValueError(f"binary output register {self.register} not in 75..77")
        self.table.masks_for(self.fields)

    @property
    def rate_divisor(self) -> int:
        return rate_divisor(self.rate_hz)

    @property
    def groups_and_masks(self) -> tuple[int, tuple[int, ...]]:
        return self.table.masks_for(self.fields)

    def layout(self) -> BinaryLayout:
        groups, masks = self.groups_and_masks
        return BinaryLayout(groups, masks, self.table)

    @property
    def packet_length(self) -> int:
        return self.layout().length

    def register_fields(self) -> tuple[str, ...]:
        """The fields of ``$VNWRG,75,...`` after the register number."""
        groups, masks = self.groups_and_masks
        return (str(self.serial_port), str(self.rate_divisor), f"{groups:02X}",
                *(f"{m:04X}" for m in masks))

    def command(self) -> bytes:
        """``$VNWRG,75,<port>,<divisor>,<groups>,<masks...>*CS\\r\\n``."""
        return encode_command("WRG", str(self.register), *self.register_fields())


def rate_divisor(rate_hz: float) -> int:
    """Rate divisor for a binary output rate: 800 Hz / rate (400 Hz -> 2, 800 Hz -> 1).

    Raises:
        ValueError: the rate is not 800 Hz divided by a positive integer.
    """
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"binary output rate {rate_hz!r} Hz must be positive")
    div = IMU_RATE_BASE_HZ / rate_hz
    rounded = round(div)
    if rounded < 1 or abs(div - rounded) > 1e-9 * div:
        raise ValueError(f"binary output rate {rate_hz} Hz is not {IMU_RATE_BASE_HZ} Hz / an "
                         f"integer (e.g. 800, 400, 200, 100)")
    return rounded


def required_bps(packet_length: int, rate_hz: float) -> float:
    """Line bits per second a binary output needs (10 bits per byte)."""
    return packet_length * BITS_PER_BYTE * rate_hz


def minimum_baud(packet_length: int, rate_hz: float,
                 max_utilisation: float = DEFAULT_MAX_LINK_UTILISATION) -> int:
    """Smallest standard baud rate that carries the output with head-room.

    Raises:
        InsufficientBaudError: not even 921600 baud suffices.
    """
    need = required_bps(packet_length, rate_hz)
    for baud in STANDARD_BAUDS:
        if need <= baud * max_utilisation:
            return baud
    raise InsufficientBaudError(
        f"{packet_length}-byte packets at {rate_hz} Hz need {need:.0f} bit/s; even "
        f"{STANDARD_BAUDS[-1]} baud carries only {STANDARD_BAUDS[-1] * max_utilisation:.0f} "
        f"at {max_utilisation:.0%} use: select fewer fields or a lower rate", need, None)


def check_baud(baud: int, config: BinaryOutputConfig,
               max_utilisation: float = DEFAULT_MAX_LINK_UTILISATION) -> None:
    """Refuse a baud rate too slow for an output configuration.

    Raises:
        InsufficientBaudError: naming the required and the given rate.
        ValueError: ``baud`` is not a VN-100 baud rate.
    """
    if baud not in STANDARD_BAUDS:
        raise ValueError(f"{baud} is not a VN-100 baud rate {STANDARD_BAUDS}")
    length = config.packet_length
    need = required_bps(length, config.rate_hz)
    if need > baud * max_utilisation:
        best = minimum_baud(length, config.rate_hz, max_utilisation)
        raise InsufficientBaudError(
            f"{baud} baud is too slow for {length}-byte packets ({', '.join(config.fields)}) at "
            f"{config.rate_hz} Hz: they need {need:.0f} bit/s; use at least {best} baud",
            need, baud)


# --------------------------------------------------------------------------------------------
# ASCII commands
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class AsciiMessage:
    """A checked ASCII message: ``command`` without the ``VN`` prefix (``"RRG"``, ``"YMR"``)
    and its comma-separated fields as strings."""

    command: str
    fields: tuple[str, ...]
    raw: bytes = b""

    def floats(self) -> tuple[float, ...]:
        """The fields as numbers (async outputs such as YMR)."""
        try:
            return tuple(float(f) for f in self.fields)
        except ValueError:
            raise Vn100FormatError(f"non-numeric field in {self.command}", self.raw) from None


def encode_command(command: str, *fields: object) -> bytes:
    """``$VN<command>,<fields>*CS\\r\\n`` with the XOR checksum."""
    if not re.fullmatch(r"[A-Z]{3}", command):
        raise ValueError(f"VN-100 command {command!r} is not three capital letters")
    parts = [f"VN{command}"] + [str(f) for f in fields]
    body = ",".join(parts).encode("ascii")
    if any(c in body for c in b"$*\r\n"):
        raise ValueError(f"VN-100 command fields may not contain $, *, CR or LF: {body!r}")
    return b"$" + body + f"*{ascii_checksum(body):02X}\r\n".encode("ascii")


def encode_read_register(register: int) -> bytes:
    return encode_command("RRG", int(register))


def encode_write_register(register: int, *values: object) -> bytes:
    return encode_command("WRG", int(register), *values)


def encode_set_baud(baud: int) -> bytes:
    """``$VNWRG,5,<baud>``: the sensor answers at the old rate, then switches."""
    if baud not in STANDARD_BAUDS:
        raise ValueError(f"{baud} is not a VN-100 baud rate {STANDARD_BAUDS}")
    return encode_write_register(Register.BAUD_RATE, baud)


def encode_write_settings() -> bytes:
    """``$VNWNV``: save settings to flash (about 500 ms)."""
    return encode_command("WNV")


def encode_restore_factory() -> bytes:
    return encode_command("RFS")


def encode_reset() -> bytes:
    return encode_command("RST")


def parse_ascii(line: bytes) -> AsciiMessage:
    """Check and split one ASCII message (with or without the trailing CR LF).

    Returns:
        The message. ``$VNERR`` is returned like any message; see :func:`raise_for_error`.

    Raises:
        Vn100FormatError: not ``$VN<CMD>[,fields]*CS``.
        Vn100ChecksumError: the XOR checksum (2 hex digits) or CRC16 (4) does not match.
    """
    raw = bytes(line)
    text = raw.rstrip(b"\r\n")
    star = text.rfind(b"*")
    if not text.startswith(b"$VN") or star < 0:
        raise Vn100FormatError("not a $VN...*CS message", raw)
    body, cs = text[1:star], text[star + 1:]
    if any(c < 0x20 or c > 0x7E for c in body):
        raise Vn100FormatError("non-printable byte in ASCII message", raw)
    parts = body.decode("ascii").split(",")
    command = parts[0][2:]
    if not re.fullmatch(r"[A-Z]{3}", command):
        raise Vn100FormatError(f"command {command!r} is not three capital letters", raw)
    if cs.upper() != b"XX":
        try:
            value = int(cs, 16)
        except ValueError:
            raise Vn100FormatError("checksum is not hexadecimal", raw) from None
        if len(cs) == 2:
            expected = ascii_checksum(body)
        elif len(cs) == 4:
            expected = crc16_xmodem(body)
        else:
            raise Vn100FormatError("checksum is neither 2 nor 4 hex digits", raw)
        if value != expected:
            raise Vn100ChecksumError(f"ASCII checksum {cs.decode()} != {expected:0{len(cs)}X}",
                                     raw)
    return AsciiMessage(command, tuple(parts[1:]), raw)


def device_error(message: AsciiMessage) -> Vn100DeviceError | None:
    """The typed error of a ``$VNERR`` message, None for any other message."""
    if message.command != "ERR":
        return None
    try:
        code = int(message.fields[0], 16)
    except (IndexError, ValueError):
        raise Vn100FormatError("$VNERR without a hexadecimal code", message.raw) from None
    return Vn100DeviceError(code, message.raw)


def raise_for_error(message: AsciiMessage) -> AsciiMessage:
    err = device_error(message)
    if err is not None:
        raise err
    return message


def register_reply_values(message: AsciiMessage, register: int) -> tuple[str, ...]:
    """The values of a RRG/WRG reply for ``register``.

    Raises:
        Vn100DeviceError: the reply is ``$VNERR``.
        Vn100FormatError: the reply is for another command or register.
    """
    raise_for_error(message)
    if message.command not in ("RRG", "WRG") or not message.fields:
        raise Vn100FormatError(f"expected a register reply, got {message.command}",
                               message.raw)
    try:
        reg = int(message.fields[0])
    except ValueError:
        raise Vn100FormatError("register number is not an integer", message.raw) from None
    if reg != int(register):
        raise Vn100FormatError(f"reply for register {reg}, expected {int(register)}",
                               message.raw)
    return message.fields[1:]


def baud_search_order(target: int, last_known: int | None = None) -> tuple[int, ...]:
    """Baud rates to try, most likely first, when the sensor's rate is unknown.

    The negotiation (see ``drivers.vn100``): for each candidate, set the host port to it,
    send ``$VNRRG,5`` and wait briefly for a valid reply. Once one answers, if its rate is not
    the target, send ``$VNWRG,5,<target>`` (answered at the old rate), switch the host port,
    and confirm with ``$VNRRG,5`` at the target.
    """
    if target not in STANDARD_BAUDS:
        raise ValueError(f"{target} is not a VN-100 baud rate {STANDARD_BAUDS}")
    order = [b for b in (last_known, target, FACTORY_BAUD) if b is not None]
    order += sorted(STANDARD_BAUDS, reverse=True)
    seen: list[int] = []
    for b in order:
        if b not in seen:
            seen.append(b)
    return tuple(seen)


# --------------------------------------------------------------------------------------------
# Frames: NED/FRD -> ENU/FLU (REP-103)
# --------------------------------------------------------------------------------------------

def quaternion_multiply(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    """Hamilton product ``a (x) b`` of quaternions in (x, y, z, w) order."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array((aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz))


_S = math.sqrt(0.5)
Q_ENU_NED = (_S, _S, 0.0, 0.0)
"""180 deg about (1, 1, 0)/sqrt(2): x_E = y_N, y_E = x_N, z_E = -z_N."""
Q_FRD_FLU = (1.0, 0.0, 0.0, 0.0)
"""180 deg about x."""


def quaternion_ned_frd_to_enu_flu(q_xyzw: Sequence[float]) -> np.ndarray:
    """Orientation of FRD in NED -> orientation of FLU in ENU, (x, y, z, w), w >= 0."""
    q = quaternion_multiply(quaternion_multiply(Q_ENU_NED, q_xyzw), Q_FRD_FLU)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def vector_frd_to_flu(v: Sequence[float]) -> np.ndarray:
    """A body-frame vector (angular rate, acceleration) from FRD to FLU: (x, -y, -z)."""
    return np.array((v[0], -v[1], -v[2]), dtype=float)


def ypr_deg_to_quaternion_ned_frd(ypr_deg: Sequence[float]) -> np.ndarray:
    """VectorNav yaw, pitch, roll (deg; Z-Y-X intrinsic, NED) -> quaternion (x, y, z, w)."""
    y, p, r = (math.radians(a) / 2.0 for a in ypr_deg)
    qz = (0.0, 0.0, math.sin(y), math.cos(y))
    qy = (0.0, math.sin(p), 0.0, math.cos(p))
    qx = (math.sin(r), 0.0, 0.0, math.cos(r))
    return quaternion_multiply(quaternion_multiply(qz, qy), qx)


@dataclass(frozen=True)
class ImuReading:
    """A sample in ROS frames (REP-103): orientation of FLU in ENU, body vectors in FLU.

    Arrays are float64: ``orientation_xyzw`` (4,) or None when the output has no orientation,
    ``angular_velocity_rad_per_s`` (3,), ``linear_acceleration_m_per_s2`` (3,) (specific force:
    +9.81 on z when level and still), ``stamp_ns`` host time.
    """

    stamp_ns: int | None
    orientation_xyzw: np.ndarray | None
    angular_velocity_rad_per_s: np.ndarray | None
    linear_acceleration_m_per_s2: np.ndarray | None


def to_enu_flu(sample: Vn100Sample) -> ImuReading:
    """Convert a device sample (NED/FRD) to ROS frames. Orientation comes from the quaternion
    field, else from YawPitchRoll, else None (the node then sets orientation covariance -1);
    a quaternion that is not finite or far from unit norm also gives None."""
    q = None
    if sample.quaternion_xyzw is not None:
        norm = math.sqrt(math.fsum(v * v for v in sample.quaternion_xyzw))
        if 0.5 < norm < 1.5:  # False for NaN and inf too: an invalid attitude is no attitude
            q = quaternion_ned_frd_to_enu_flu(sample.quaternion_xyzw)
    elif sample.ypr_deg is not None and all(math.isfinite(a) for a in sample.ypr_deg):
        q = quaternion_ned_frd_to_enu_flu(ypr_deg_to_quaternion_ned_frd(sample.ypr_deg))
    rate = sample.angular_rate_rad_per_s
    if rate is None:
        rate = sample.imu_gyro_rad_per_s
    acc = sample.accel_m_per_s2
    if acc is None:
        acc = sample.imu_accel_m_per_s2
    return ImuReading(sample.host_time_ns, q,
                      None if rate is None else vector_frd_to_flu(rate),
                      None if acc is None else vector_frd_to_flu(acc))


# --------------------------------------------------------------------------------------------
# Stream parser
# --------------------------------------------------------------------------------------------

Vn100Event = Union[Vn100Sample, AsciiMessage, Vn100DeviceError, Vn100ProtocolError]


class Vn100StreamParser:
    """Incremental parser of the interleaved binary and ASCII stream.

    Feed bytes in any chunks; get samples, ASCII messages, ``$VNERR`` as
    :class:`Vn100DeviceError`, and :class:`Vn100ProtocolError` subclasses, in stream order.
    Never raises on bad input, never waits: an undecided tail stays buffered until more bytes
    or :meth:`flush`. Resynchronisation: a ``0xFA`` whose groups and masks name no known layout
    is garbage; a bad CRC resumes at the next sync candidate (``0xFA`` or ``$``) inside the
    failed packet, so one dropped byte costs one packet, not two.

    Args:
        table: the binary fields known (default: the common group).
        max_ascii_length: longest ASCII message accepted.
    """

    def __init__(self, table: BinaryFieldTable | None = None,
                 max_ascii_length: int = MAX_ASCII_LENGTH):
        self._table = table if table is not None else BinaryFieldTable()
        self._max_ascii = max_ascii_length
        self._buf = bytearray()
        self._layouts: dict[bytes, BinaryLayout | None] = {}
        self._sync_re = re.compile(rb"[\xfa$]")
        self._printable_re = re.compile(rb"[\x20-\x7e]*")

    @property
    def pending(self) -> int:
        return len(self._buf)

    def reset(self) -> None:
        self._buf.clear()

    def _layout(self, key: bytes) -> BinaryLayout | None:
        try:
            return self._layouts[key]
        except KeyError:
            pass
        groups = key[0]
        masks = struct.unpack(f"<{(len(key) - 1) // 2}H", key[1:])
        layout = None
        if groups & ~self._table.groups & 0xFF == 0 and not any(m & 0x8000 for m in masks) \
                and all(masks):
            try:
                layout = BinaryLayout(groups, masks, self._table)
            except ValueError:
                layout = None
        if len(self._layouts) < 64:  # bounded: random garbage must not grow the cache
            self._layouts[key] = layout
        return layout

    def feed(self, data: bytes) -> list[Vn100Event]:
        buf = self._buf
        buf += data
        out: list[Vn100Event] = []
        n = len(buf)
        pos = 0
        sync_search = self._sync_re.search
        while pos < n:
            m = sync_search(buf, pos)
            if m is None:
                out.append(Vn100GarbageError("bytes outside any message", buf[pos:n]))
                pos = n
                break
            i = m.start()
            if i > pos:
                out.append(Vn100GarbageError("bytes outside any message", buf[pos:i]))
                pos = i
            if buf[i] == SYNC:
                if i + 2 > n:
                    break
                groups = buf[i + 1]
                ngroups = bin(groups & 0x7F).count("1")
                if groups == 0 or groups & Group.EXTENSION or groups & ~self._table.groups:
                    out.append(Vn100GarbageError("sync byte without a known group", buf[i:i + 1]))
                    pos = i + 1
                    continue
                if i + 2 + 2 * ngroups > n:
                    break
                layout = self._layout(bytes(buf[i + 1:i + 2 + 2 * ngroups]))
                if layout is None:
                    out.append(Vn100GarbageError("sync byte without a known field mask",
                                                 buf[i:i + 1]))
                    pos = i + 1
                    continue
                end = i + layout.length
                if end > n:
                    break
                if binascii.crc_hqx(buf[i + 1:end], 0) == 0:
                    out.append(layout.parse(buf, i))
                    pos = end
                    continue
                m2 = sync_search(buf, i + 1, end)
                j = end if m2 is None else m2.start()
                out.append(Vn100CrcError("binary packet CRC mismatch", buf[i:j]))
                pos = j
                continue
            # ASCII: '$' then printable bytes then CR LF
            e = self._printable_re.match(buf, i + 1).end()
            k = buf.find(b"$", i + 1, e)
            if k >= 0:  # a lost line end: the next message starts inside this one
                out.append(Vn100TruncatedError("ASCII message cut by the next '$'", buf[i:k]))
                pos = k
                continue
            if e - i > self._max_ascii:
                out.append(Vn100GarbageError("ASCII run longer than any message", buf[i:e]))
                pos = e
                continue
            if e >= n:
                break
            term = buf[e]
            if term == 0x0D:
                if e + 1 >= n:
                    break
                stop = e + 2 if buf[e + 1] == 0x0A else e + 1
            elif term == 0x0A:
                stop = e + 1
            else:
                cls = Vn100TruncatedError if b"*" in buf[i:e] else Vn100GarbageError
                out.append(cls("ASCII message cut by a non-printable byte", buf[i:e]))
                pos = e
                continue
            out.append(self._ascii_event(bytes(buf[i:stop])))
            pos = stop
        del buf[:pos]
        return out

    @staticmethod
    def _ascii_event(line: bytes) -> Vn100Event:
        try:
            msg = parse_ascii(line)
            err = device_error(msg)
        except Vn100ProtocolError as exc:
            return exc
        return msg if err is None else err

    def flush(self) -> list[Vn100Event]:
        """End of input: a buffered partial message is a :class:`Vn100TruncatedError`."""
        if not self._buf:
            return []
        data = bytes(self._buf)
        self._buf.clear()
        return [Vn100TruncatedError("input ended inside a message", data)]
