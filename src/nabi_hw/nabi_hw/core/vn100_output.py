"""VN-100 binary output configuration and the serial link it needs: rates, baud rates, and the
baud-rate negotiation order (protocols.md, "VectorNav VN-100"). No I/O.

Rates: binary output rate = 800 Hz / rate divisor (not 1000 Hz: the mistake behind "rates below
the setting" in other drivers). A serial byte costs 10 bits (8N1), so a packet of L bytes at
f Hz needs ``10 L f`` baud; :func:`minimum_baud` picks the smallest standard rate that leaves
head-room for command replies and refuses when none does.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .vn100_ascii import Register, encode_command, encode_write_register
from .vn100_binary import BinaryFieldTable, BinaryLayout
from .vn100_errors import InsufficientBaudError

IMU_RATE_BASE_HZ = 800
"""Binary output rate = IMU_RATE_BASE_HZ / divisor (protocols.md)."""
STANDARD_BAUDS = (9600, 19200, 38400, 57600, 115200, 128000, 230400, 460800, 921600)
FACTORY_BAUD = 115200
BITS_PER_BYTE = 10
"""8 data bits + start + stop."""
DEFAULT_MAX_LINK_UTILISATION = 0.85
"""Fraction of the baud rate binary output may use; the rest is for command replies."""

DEFAULT_OUTPUT_FIELDS = ("TimeStartup", "Quaternion", "AngularRate", "Accel")
"""What NABi-2 configures: sensor time for stamping, orientation, rate and acceleration."""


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
        r"""``$VNWRG,75,<port>,<divisor>,<groups>,<masks...>*CS\r\n``."""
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


def encode_set_baud(baud: int) -> bytes:
    """``$VNWRG,5,<baud>``: the sensor answers at the old rate, then switches."""
    if baud not in STANDARD_BAUDS:
        raise ValueError(f"{baud} is not a VN-100 baud rate {STANDARD_BAUDS}")
    return encode_write_register(Register.BAUD_RATE, baud)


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
