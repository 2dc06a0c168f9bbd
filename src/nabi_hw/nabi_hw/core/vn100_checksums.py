"""VN-100 checksums (protocols.md, "VectorNav VN-100"). No I/O.

Binary packets end in CRC-16/XMODEM (poly 0x1021, init 0, no reflection) over every byte after
the sync, so running it over a whole packet including its CRC gives 0 -- the check used by the
parser. ``binascii.crc_hqx`` is exactly this CRC in C; :func:`crc16_xmodem_reference` is the
table-driven version it is tested against. ASCII messages carry the XOR of the bytes strictly
between ``$`` and ``*`` (:func:`ascii_checksum`) or, in the four-digit form, the same CRC16.
"""
from __future__ import annotations

import binascii
import functools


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
