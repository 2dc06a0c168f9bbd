"""BEAR actuator register tables, as data (protocols.md, "Configuration registers" and
"Status registers"; Westwood Robotics' BEAR manual v0.2.6).

A register is named, addressed within one of two banks (``config``: persistent after SAVE_CFG;
``status``: volatile), typed (``f32`` or ``u32``, 4 bytes little-endian on the wire), and carries
its unit, whether it is read-only and its valid range. Firmware revisions moved registers around
(older firmware put other registers at 0x13, 0x1A and 0x0F), so nothing in the protocol code
hard-codes an address: everything is looked up by name in a :class:`RegisterTable`, and a
different firmware gets a different table built from the same :class:`Register` records.
"""
from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass
from typing import Iterable, Literal

Bank = Literal["config", "status"]
RegisterType = Literal["f32", "u32"]

_STRUCT_CODE = {"f32": "f", "u32": "I"}
_U32_MAX = 0xFFFF_FFFF


class Mode(enum.IntEnum):
    """Control mode, config register ``mode`` (protocols.md, "Modes")."""

    TORQUE = 0
    """iq/id current loops only; output torque ~ iq * K_T."""
    VELOCITY = 1
    POSITION = 2
    FORCE = 3
    """Direct force: spring-damper about goal_position plus goal_iq feed-forward."""


FORCE_GAIN_UNITS = ("a_per_rad", "nm_per_rad")
"""How the actuator may read ``p_gain_force`` / ``d_gain_force`` in mode 3 (direct force); the
BEAR manual gives no unit. ``a_per_rad``: the law is evaluated in amperes,
``iq = goal_iq + P (goal_position - q) - D qd`` (P in A/rad, D in A s/rad); ``nm_per_rad``: the
spring is in output torque, ``tau = K_T goal_iq + P (goal_position - q) - D qd`` (P in N m/rad,
D in N m s/rad). A K_T of 0.53 N m/A makes the two differ by 1.89x in stiffness. Configuration
key ``bear.force_gain_unit`` (driver) and the emulators' ``force_gain_unit``; settled on the robot
by the first-power-on procedure in src/nabi_hw/README.md."""


def force_gain_scale(unit: str, torque_constant_nm_per_a: float) -> float:
    """Register value per N m/rad of joint stiffness (and per N m s/rad of damping)."""
    if unit == "a_per_rad":
        return 1.0 / torque_constant_nm_per_a
    if unit == "nm_per_rad":
        return 1.0
    raise ValueError(f"force gain unit {unit!r} is not one of {FORCE_GAIN_UNITS}")


class TorqueEnable(enum.IntEnum):
    """Values of status register ``torque_enable``."""

    OFF = 0
    ON = 1
    CRITICAL_ERROR = 2
    DAMPING = 3
    """Hardware damping / e-stop; cleared by writing OFF once the e-stop pin is grounded."""


@dataclass(frozen=True)
class Register:
    """One BEAR register.

    Attributes:
        name: snake_case name, unique within its bank.
        address: register address within the bank (0..255).
        bank: ``"config"`` or ``"status"``.
        type: ``"f32"`` or ``"u32"``.
        unit: SI unit (``"rad"``, ``"A"``, ``"us"`` ...) or ``""`` for enumerations and counts.
        read_only: True for measurements (present_*, temperatures, voltage, error words).
        minimum, maximum: inclusive valid range of the value in ``unit``.
        description: one line for humans.
    """

    name: str
    address: int
    bank: Bank
    type: RegisterType
    unit: str = ""
    read_only: bool = False
    minimum: float = -math.inf
    maximum: float = math.inf
    description: str = ""

    def __post_init__(self) -> None:
        if not 0 <= self.address <= 0xFF:
            raise ValueError(f"register {self.name}: address {self.address} not in 0..255")
        if self.bank not in ("config", "status"):
            raise ValueError(f"register {self.name}: bank {self.bank!r} is not config/status")
        if self.type not in _STRUCT_CODE:
            raise ValueError(f"register {self.name}: type {self.type!r} is not f32/u32")
        if self.minimum > self.maximum:
            raise ValueError(f"register {self.name}: minimum > maximum")

    @property
    def struct_code(self) -> str:
        """The ``struct`` format character of the value (``f`` or ``I``)."""
        return _STRUCT_CODE[self.type]

    def check(self, value: float) -> float | int:
        """Validate a value about to be written; return it in its wire type.

        Raises:
            ValueError: the register is read-only, the value is NaN/inf, out of range, or not
                an integer for a u32 register.
        """
        if self.read_only:
            raise ValueError(f"register {self.bank}.{self.name} is read-only")
        if isinstance(value, bool):
            value = int(value)
        if self.type == "u32":
            if isinstance(value, float):
                if not value.is_integer():
                    raise ValueError(f"{self.bank}.{self.name}: {value!r} is not an integer")
                value = int(value)
            value = int(value)
            if not 0 <= value <= _U32_MAX:
                raise ValueError(f"{self.bank}.{self.name}: {value} does not fit u32")
        else:
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{self.bank}.{self.name}: {value!r} is not finite")
        if not self.minimum <= value <= self.maximum:
            raise ValueError(f"{self.bank}.{self.name}: {value!r} {self.unit} outside "
                             f"[{self.minimum}, {self.maximum}]")
        return value

    def pack(self, value: float) -> bytes:
        """The 4 wire bytes of an (already checked) value."""
        return struct.pack("<" + self.struct_code, value)

    def unpack(self, data: bytes) -> float | int:
        """Decode 4 wire bytes."""
        return struct.unpack("<" + self.struct_code, data)[0]


class RegisterTable:
    """The registers of one firmware revision, looked up by name or by (bank, address)."""

    def __init__(self, registers: Iterable[Register]):
        self._by_name: dict[tuple[str, str], Register] = {}
        self._by_address: dict[tuple[str, int], Register] = {}
        for reg in registers:
            if (reg.bank, reg.name) in self._by_name:
                raise ValueError(f"duplicate register name {reg.bank}.{reg.name}")
            if (reg.bank, reg.address) in self._by_address:
                raise ValueError(f"duplicate address {reg.bank} 0x{reg.address:02X}")
            self._by_name[(reg.bank, reg.name)] = reg
            self._by_address[(reg.bank, reg.address)] = reg

    def status(self, name: str) -> Register:
        """A status register by name. Raises KeyError naming the register."""
        return self._get("status", name)

    def config(self, name: str) -> Register:
        """A config register by name. Raises KeyError naming the register."""
        return self._get("config", name)

    def _get(self, bank: str, name: str) -> Register:
        try:
            return self._by_name[(bank, name)]
        except KeyError:
            raise KeyError(f"no {bank} register named {name!r} in this table") from None

    def at(self, bank: Bank, address: int) -> Register | None:
        """The register at an address, or None if this firmware has none there."""
        return self._by_address.get((bank, address))

    def bank(self, bank: Bank) -> tuple[Register, ...]:
        """All registers of a bank in address order."""
        return tuple(sorted((r for r in self._by_address.values() if r.bank == bank),
                            key=lambda r: r.address))

    def __iter__(self):
        return iter(self._by_name.values())


_PI8 = 8 * math.pi


def _cfg(name, address, type_, unit="", lo=-math.inf, hi=math.inf, desc=""):
    return Register(name, address, "config", type_, unit, False, lo, hi, desc)


def _st(name, address, type_, unit="", lo=-math.inf, hi=math.inf, read_only=False, desc=""):
    return Register(name, address, "status", type_, unit, read_only, lo, hi, desc)


CONFIG_REGISTERS_V026: tuple[Register, ...] = (
    _cfg("id", 0x00, "u32", "", 0, 252, "actuator ID on the bus"),
    _cfg("mode", 0x01, "u32", "", 0, 3, "0 torque, 1 velocity, 2 position, 3 direct force"),
    _cfg("baudrate", 0x02, "u32", "", desc="bus rate; encoding undocumented, do not write"),
    _cfg("homing_offset", 0x03, "f32", "rad"),
    _cfg("p_gain_id", 0x04, "f32", "", 0.0), _cfg("i_gain_id", 0x05, "f32", "", 0.0),
    _cfg("d_gain_id", 0x06, "f32", "", 0.0),
    _cfg("p_gain_iq", 0x07, "f32", "", 0.0), _cfg("i_gain_iq", 0x08, "f32", "", 0.0),
    _cfg("d_gain_iq", 0x09, "f32", "", 0.0),
    _cfg("p_gain_velocity", 0x0A, "f32", "", 0.0), _cfg("i_gain_velocity", 0x0B, "f32", "", 0.0),
    _cfg("d_gain_velocity", 0x0C, "f32", "", 0.0),
    _cfg("p_gain_position", 0x0D, "f32", "", 0.0), _cfg("i_gain_position", 0x0E, "f32", "", 0.0),
    _cfg("d_gain_position", 0x0F, "f32", "", 0.0),
    _cfg("p_gain_force", 0x10, "f32", "A/rad", 0.0, desc="direct force mode spring"),
    _cfg("i_gain_force", 0x11, "f32", "", 0.0),
    _cfg("d_gain_force", 0x12, "f32", "A/(rad/s)", 0.0, desc="direct force mode damper"),
    _cfg("limit_acc_max", 0x13, "f32", "rad/s^2", 0.0, 1e5),
    _cfg("limit_i_max", 0x14, "f32", "A", 0.0, 100.0, "applies to iq and id"),
    _cfg("limit_velocity_max", 0x15, "f32", "rad/s", 0.0),
    _cfg("limit_position_min", 0x16, "f32", "rad", -_PI8, _PI8),
    _cfg("limit_position_max", 0x17, "f32", "rad", -_PI8, _PI8),
    _cfg("min_voltage", 0x18, "f32", "V", 0.0), _cfg("max_voltage", 0x19, "f32", "V", 0.0),
    _cfg("watchdog_timeout", 0x1A, "u32", "us", 0, 10_000_000,
         "0 off; fires only in mode 0 with torque enabled"),
    _cfg("temp_limit_low", 0x1B, "f32", "C", desc="derating starts"),
    _cfg("temp_limit_high", 0x1C, "f32", "C", desc="shutdown"),
)
"""Config bank of firmware v0.2.6 (protocols.md)."""

STATUS_REGISTERS_V026: tuple[Register, ...] = (
    _st("torque_enable", 0x00, "u32", "", 0, 3, desc="0 off, 1 on, 2 critical error, 3 damping"),
    _st("homing_complete", 0x01, "u32", "", 0, 1),
    _st("goal_id", 0x02, "f32", "A", desc="keep 0"),
    _st("goal_iq", 0x03, "f32", "A", desc="modes 0 and 3 (feed-forward in 3)"),
    _st("goal_velocity", 0x04, "f32", "rad/s", desc="mode 1"),
    _st("goal_position", 0x05, "f32", "rad", desc="modes 2 and 3"),
    _st("present_id", 0x06, "f32", "A", read_only=True),
    _st("present_iq", 0x07, "f32", "A", read_only=True),
    _st("present_velocity", 0x08, "f32", "rad/s", read_only=True),
    _st("present_position", 0x09, "f32", "rad", read_only=True),
    _st("input_voltage", 0x0A, "f32", "V", read_only=True),
    _st("winding_temperature", 0x0B, "f32", "C", read_only=True),
    _st("powerstage_temperature", 0x0C, "f32", "C", read_only=True),
    _st("ic_temperature", 0x0D, "f32", "C", read_only=True),
    _st("error_status", 0x0E, "u32", "", read_only=True, desc="not on every firmware"),
    _st("warning_status", 0x0F, "u32", "", read_only=True, desc="not on every firmware"),
)
"""Status bank of firmware v0.2.6 (protocols.md)."""


def default_register_table() -> RegisterTable:
    """The register table of firmware v0.2.6, the one NABi-2's actuators run."""
    return RegisterTable(CONFIG_REGISTERS_V026 + STATUS_REGISTERS_V026)
