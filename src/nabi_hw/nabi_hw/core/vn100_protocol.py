"""VectorNav VN-100 serial protocol, no I/O: one import for all of it.

Facts from protocols.md ("VectorNav VN-100"; VN-100 user manual). The protocol is split by
concern; this module re-exports every public name so that
``from nabi_hw.core import vn100_protocol as vn`` keeps working:

==========================  ================================================================
:mod:`.vn100_errors`        the typed errors (``Vn100ProtocolError`` and its kinds, carrying
                            the offending bytes; ``$VNERR`` as ``Vn100DeviceError``)
:mod:`.vn100_checksums`     CRC-16/XMODEM of binary packets, the XOR checksum of ASCII ones
:mod:`.vn100_binary`        binary output: groups, the field table, packet layouts, samples
:mod:`.vn100_ascii`         ASCII messages ``$VN<CMD>,fields*CS``, register read/write
                            commands and the checks of their replies
:mod:`.vn100_output`        the binary output configuration (register 75), output rates, baud
                            rates and the baud-rate negotiation order
:mod:`.vn100_frames`        device frames (orientation of FRD in NED) to ROS frames (FLU in
                            ENU, REP-103)
:mod:`.vn100_quaternion`    the quaternion product and the NED/FRD -> ENU/FLU change
:mod:`.vn100_stream`        the parser of the interleaved binary and ASCII byte stream
==========================  ================================================================
"""
from __future__ import annotations

from .vn100_ascii import (MAX_ASCII_LENGTH, AsciiMessage, Register, device_error,
                          encode_command, encode_read_register, encode_reset,
                          encode_restore_factory, encode_write_register, encode_write_settings,
                          parse_ascii, raise_for_error, register_reply_values)
from .vn100_binary import (COMMON_GROUP_FIELDS, SYNC, BinaryField, BinaryFieldTable,
                           BinaryLayout, Group, Vn100Sample)
from .vn100_checksums import (ascii_checksum, crc16_xmodem, crc16_xmodem_reference,
                              crc16_xmodem_table)
from .vn100_errors import (InsufficientBaudError, Vn100ChecksumError, Vn100CrcError,
                           Vn100DeviceError, Vn100Error, Vn100ErrorCode, Vn100FormatError,
                           Vn100GarbageError, Vn100ProtocolError, Vn100TimeoutError,
                           Vn100TruncatedError)
from .vn100_frames import ImuReading, to_enu_flu, vector_frd_to_flu, ypr_deg_to_quaternion_ned_frd
from .vn100_output import (BITS_PER_BYTE, DEFAULT_MAX_LINK_UTILISATION, DEFAULT_OUTPUT_FIELDS,
                           FACTORY_BAUD, IMU_RATE_BASE_HZ, STANDARD_BAUDS, BinaryOutputConfig,
                           baud_search_order, check_baud, encode_set_baud, minimum_baud,
                           rate_divisor, required_bps)
from .vn100_quaternion import (Q_ENU_NED, Q_FRD_FLU, quaternion_multiply,
                               quaternion_ned_frd_to_enu_flu)
from .vn100_stream import Vn100Event, Vn100StreamParser

__all__ = [
    # errors
    "Vn100ErrorCode", "Vn100Error", "Vn100ProtocolError", "Vn100CrcError", "Vn100ChecksumError",
    "Vn100FormatError", "Vn100TruncatedError", "Vn100GarbageError", "Vn100DeviceError",
    "Vn100TimeoutError", "InsufficientBaudError",
    # checksums
    "crc16_xmodem_table", "crc16_xmodem_reference", "crc16_xmodem", "ascii_checksum",
    # binary output
    "SYNC", "Group", "BinaryField", "COMMON_GROUP_FIELDS", "Vn100Sample", "BinaryFieldTable",
    "BinaryLayout",
    # ASCII
    "MAX_ASCII_LENGTH", "Register", "AsciiMessage", "encode_command", "encode_read_register",
    "encode_write_register", "encode_write_settings", "encode_restore_factory", "encode_reset",
    "parse_ascii", "device_error", "raise_for_error", "register_reply_values",
    # output configuration, rates and baud
    "IMU_RATE_BASE_HZ", "STANDARD_BAUDS", "FACTORY_BAUD", "BITS_PER_BYTE",
    "DEFAULT_MAX_LINK_UTILISATION", "DEFAULT_OUTPUT_FIELDS", "BinaryOutputConfig",
    "rate_divisor", "required_bps", "minimum_baud", "check_baud", "encode_set_baud",
    "baud_search_order",
    # frames
    "quaternion_multiply", "Q_ENU_NED", "Q_FRD_FLU", "quaternion_ned_frd_to_enu_flu",
    "vector_frd_to_flu", "ypr_deg_to_quaternion_ned_frd", "ImuReading", "to_enu_flu",
    # stream
    "Vn100Event", "Vn100StreamParser",
]
