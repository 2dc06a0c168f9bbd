"""The base of every protocol error of the device cores (BEAR bus, VN-100): bytes that are not
a valid packet or message, carried with the error (STYLE.md 9). No I/O.

Each device keeps its own typed hierarchy (``BearProtocolError`` and its checksum, length, ID,
truncated, garbage and status-byte errors; ``Vn100ProtocolError`` and its CRC, checksum, format,
truncated and garbage errors); both derive from :class:`ProtocolError`, which holds the
offending bytes in ``data`` and shows the first of them in the message.
"""
from __future__ import annotations

from nabi_model.errors import NabiError


def hex_excerpt(data: bytes, limit: int = 48) -> str:
    """The first ``limit`` bytes as hex pairs, and the total length when there are more."""
    text = data[:limit].hex(" ")
    return text + (f" ... ({len(data)} bytes)" if len(data) > limit else "")


def with_bytes(message: str, data: bytes) -> str:
    """``message [ff ff 01 ...]``, or just the message when there are no bytes."""
    return f"{message} [{hex_excerpt(data)}]" if data else message


class ProtocolError(NabiError):
    """Bytes that are not a valid packet or message. ``data`` holds the offending bytes;
    ``kind`` names the fault for counters (``"protocol"`` here, each subclass its own)."""

    kind = "protocol"

    def __init__(self, message: str, data: bytes = b""):
        self.data = bytes(data)
        super().__init__(with_bytes(message, self.data))
