"""Errors of the BEAR bus: every malformed input becomes a typed :class:`BearProtocolError`
carrying the offending bytes (a :class:`~nabi_hw.core.protocol_errors.ProtocolError`, like the
VN-100's); a missing reply is a :class:`BearTimeoutError`. No I/O.
"""
from __future__ import annotations

from typing import Sequence

from nabi_model.errors import NabiError

from .protocol_errors import ProtocolError, with_bytes


class BearError(NabiError):
    """Base of every error about the BEAR bus."""


class BearProtocolError(BearError, ProtocolError):
    """Bytes that are not a valid packet. ``data`` holds the offending bytes."""


class BearChecksumError(BearProtocolError):
    """A complete packet whose checksum does not match."""

    kind = "checksum"

    def __init__(self, data: bytes, expected: int | None = None, received: int | None = None):
        self.expected = expected
        self.received = received
        detail = f" (expected 0x{expected:02X}, got 0x{received:02X})" if expected is not None \
            and received is not None else ""
        super().__init__(f"BEAR checksum mismatch{detail}", data)


class BearLengthError(BearProtocolError):
    """A LEN field out of range, or a packet of the wrong length for what was asked."""

    kind = "length"


class BearIdError(BearProtocolError):
    """A valid packet from an actuator that was not asked, or asked already this exchange."""

    kind = "id"

    def __init__(self, message: str, data: bytes, received_id: int):
        self.received_id = received_id
        super().__init__(message, data)


class BearTruncatedError(BearProtocolError):
    """A packet cut short: input ended (timeout) or the next header came before its end."""

    kind = "truncated"


class BearGarbageError(BearProtocolError):
    """Bytes between packets that do not start a header; skipped while resynchronising."""

    kind = "garbage"


class BearStatusByteError(BearProtocolError):
    """A reply whose error byte lacks bit 7, so it cannot be a status packet."""

    kind = "status_byte"


class BearTimeoutError(BearError):
    """No (complete) reply within the reply timeout. ``data`` holds what did arrive."""

    def __init__(self, message: str, data: bytes = b"", missing_ids: Sequence[int] = ()):
        self.data = bytes(data)
        self.missing_ids = tuple(missing_ids)
        super().__init__(with_bytes(message, self.data))
