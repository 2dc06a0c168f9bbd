"""Errors of the VN-100: bytes that are not a valid binary packet or ASCII message become a
typed :class:`Vn100ProtocolError` carrying them (a
:class:`~nabi_hw.core.protocol_errors.ProtocolError`, like the BEAR bus's); ``$VNERR`` is a
:class:`Vn100DeviceError` with its :class:`Vn100ErrorCode`. No I/O.
"""
from __future__ import annotations

import enum

from nabi_model.errors import NabiError

from .protocol_errors import ProtocolError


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


class Vn100Error(NabiError):
    """Base of every error about the VN-100."""


class Vn100ProtocolError(Vn100Error, ProtocolError):
    """Bytes that are not a valid binary packet or ASCII message; ``data`` holds them."""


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
