"""VN-100 stream parser: the interleaved binary and ASCII byte stream to samples, messages and
typed errors, in stream order; it never raises on bad input. No I/O.
"""
from __future__ import annotations

import binascii
import re
import struct
from typing import Union

from .vn100_ascii import MAX_ASCII_LENGTH, AsciiMessage, device_error, parse_ascii
from .vn100_binary import SYNC, BinaryFieldTable, BinaryLayout, Group, Vn100Sample
from .vn100_errors import (Vn100CrcError, Vn100DeviceError, Vn100GarbageError,
                           Vn100ProtocolError, Vn100TruncatedError)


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
