"""BEAR actuator bus protocol, no I/O (protocols.md, "BEAR bus"): one import for all of it.

The protocol is split by concern; this module re-exports every public name so that
``from nabi_hw.core import bear_protocol as bp`` keeps working:

==========================  ================================================================
:mod:`.bear_errors`         the typed errors (``BearProtocolError`` and its kinds, carrying
                            the offending bytes; ``BearTimeoutError``)
:mod:`.bear_packets`        framing (``FF FF | ID | LEN | INST/ERR | ... | CHK``), instruction
                            and error codes, single-actuator requests and replies
:mod:`.bear_bulk`           bulk communication (``BulkExchange``: one request, M replies per
                            cycle) and per-cycle config writes (``WriteLayout``)
:mod:`.bear_stream`         the byte-stream parser that resynchronises on the next header
==========================  ================================================================

Every malformed input becomes a typed :class:`BearProtocolError` carrying the offending bytes;
:class:`BearStreamParser` turns an arbitrary byte stream into frames and such errors and
resynchronises on the next header, and never raises on bad input.
"""
from __future__ import annotations

from .bear_bulk import (BulkExchange, BulkParseResult, BulkRequestFields, WriteLayout,
                        decode_bulk_request)
from .bear_errors import (BearChecksumError, BearError, BearGarbageError, BearIdError,
                          BearLengthError, BearProtocolError, BearStatusByteError,
                          BearTimeoutError, BearTruncatedError)
from .bear_packets import (BROADCAST_ID, ERROR_BYTE_MARKER, FAULT_FLAGS, HEADER, MAX_ACTUATOR_ID,
                           MAX_BULK_REGISTERS, MIN_LEN, WARNING_FLAGS, BearFrame, ErrorFlags,
                           Instruction, PingReply, checksum, decode_error_byte, decode_packet,
                           decode_ping_reply, decode_read_reply, encode_packet, encode_ping,
                           encode_read, encode_save_config, encode_set_position, encode_write)
from .bear_stream import BearEvent, BearStreamParser, iter_frames

__all__ = [
    # errors
    "BearError", "BearProtocolError", "BearChecksumError", "BearLengthError", "BearIdError",
    "BearTruncatedError", "BearGarbageError", "BearStatusByteError", "BearTimeoutError",
    # packets
    "HEADER", "BROADCAST_ID", "MAX_ACTUATOR_ID", "MAX_BULK_REGISTERS", "MIN_LEN",
    "ERROR_BYTE_MARKER", "Instruction", "ErrorFlags", "WARNING_FLAGS", "FAULT_FLAGS",
    "BearFrame", "checksum", "encode_packet", "decode_error_byte", "decode_packet",
    "encode_ping", "encode_read", "encode_write", "encode_save_config", "encode_set_position",
    "decode_read_reply", "PingReply", "decode_ping_reply",
    # bulk
    "BulkRequestFields", "decode_bulk_request", "BulkParseResult", "BulkExchange", "WriteLayout",
    # stream
    "BearEvent", "BearStreamParser", "iter_frames",
]
