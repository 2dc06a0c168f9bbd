"""BEAR byte-stream parser: an arbitrary byte stream to frames and typed errors, resynchronising
on the next header; it never raises on bad input. No I/O.
"""
from __future__ import annotations

from typing import Iterable, Union

from .bear_errors import (BearChecksumError, BearGarbageError, BearIdError, BearLengthError,
                          BearProtocolError, BearTruncatedError)
from .bear_packets import HEADER, MIN_LEN, BearFrame, checksum

BearEvent = Union[BearFrame, BearProtocolError]


class BearStreamParser:
    """Incremental parser: feed bytes in any chunks, get frames and typed errors in order.

    It never raises on bad input and never waits: what cannot be decided yet stays buffered
    until more bytes or :meth:`flush` (end of input, e.g. a reply timeout). Each input byte ends
    up in exactly one frame or one error. Resynchronisation: garbage before a header is one
    :class:`BearGarbageError`; a bad LEN or checksum skips to the next ``FF FF`` after the
    failed header, so a real packet hidden behind a corrupt one is still found.

    Args:
        max_length: largest LEN accepted (255 accepts everything; a driver that knows its
            replies passes their LEN so a corrupt LEN is caught at once, not after a timeout).
    """

    def __init__(self, max_length: int = 0xFF):
        if not MIN_LEN <= max_length <= 0xFF:
            raise ValueError(f"max_length {max_length} not in {MIN_LEN}..255")
        self._max_length = max_length
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        """Bytes buffered, waiting for the rest of a packet."""
        return len(self._buf)

    def reset(self) -> None:
        self._buf.clear()

    def feed(self, data: bytes) -> list[BearEvent]:
        buf = self._buf
        buf += data
        out: list[BearEvent] = []
        n = len(buf)
        pos = 0
        max_len = self._max_length
        while pos < n:
            i = buf.find(HEADER, pos)
            if i < 0:
                end = n - 1 if buf[n - 1] == 0xFF else n  # a lone FF may start the next header
                if end > pos:
                    out.append(BearGarbageError("bytes outside any packet", buf[pos:end]))
                pos = end
                break
            if i > pos:
                out.append(BearGarbageError("bytes outside any packet", buf[pos:i]))
                pos = i
            if i + 4 > n:
                break
            ident = buf[i + 2]
            if ident == 0xFF:  # FF FF FF: the header starts one byte later
                out.append(BearGarbageError("bytes outside any packet", buf[i:i + 1]))
                pos = i + 1
                continue
            length = buf[i + 3]
            if length < MIN_LEN or length > max_len or ident == 0xFD:
                j = self._next_header(i + 2, n)
                cls = BearIdError if ident == 0xFD else BearLengthError
                if cls is BearIdError:
                    out.append(BearIdError("ID 0xFD is not an actuator", buf[i:j], ident))
                else:
                    out.append(BearLengthError(f"LEN {length} outside {MIN_LEN}..{max_len}",
                                               buf[i:j]))
                pos = j
                continue
            end = i + 4 + length
            if end > n:
                break
            if sum(buf[i + 2:end]) & 0xFF == 0xFF:
                out.append(BearFrame(ident, buf[i + 4], bytes(buf[i + 5:end - 1])))
                pos = end
                continue
            j = buf.find(HEADER, i + 2, min(end + 1, n))  # a header starting inside it
            if j < 0:
                out.append(BearChecksumError(buf[i:end], checksum(buf[i + 2:end - 1]),
                                             buf[end - 1]))
                pos = end
            else:
                out.append(BearTruncatedError("packet cut short by the next header", buf[i:j]))
                pos = j
        del buf[:pos]
        return out

    def _next_header(self, start: int, n: int) -> int:
        j = self._buf.find(HEADER, start)
        if j >= 0:
            return j
        return n - 1 if self._buf[n - 1] == 0xFF and n - 1 >= start else n

    def flush(self) -> list[BearEvent]:
        """End of input: whatever is buffered is a truncated packet."""
        if not self._buf:
            return []
        data = bytes(self._buf)
        self._buf.clear()
        if data.startswith(HEADER):
            return [BearTruncatedError("input ended inside a packet", data)]
        return [BearGarbageError("bytes outside any packet", data)]


def iter_frames(events: Iterable[BearEvent]) -> list[BearFrame]:
    """Just the frames of a parser's output."""
    return [e for e in events if isinstance(e, BearFrame)]
