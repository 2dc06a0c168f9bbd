r"""VN-100 ASCII messages: ``$VN<CMD>,fields*CS\r\n``, register read and write commands, and
the checks of their replies (protocols.md, "ASCII protocol"). No I/O.

CS is the XOR of the bytes strictly between ``$`` and ``*`` as two hex digits (``*XX`` skips
the check; a four-digit CRC16 form also exists).
"""
from __future__ import annotations

import enum
import re
from dataclasses import dataclass

from .vn100_checksums import ascii_checksum, crc16_xmodem
from .vn100_errors import Vn100ChecksumError, Vn100DeviceError, Vn100FormatError

MAX_ASCII_LENGTH = 256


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
    r"""``$VN<command>,<fields>*CS\r\n`` with the XOR checksum."""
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
