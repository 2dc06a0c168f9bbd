"""BEAR protocol core: byte-exact vectors, round trips, every malformed-frame class."""
import math
import struct

import pytest

from nabi_hw.core import bear_protocol as bp
from nabi_hw.core.bear_registers import (CONFIG_REGISTERS_V026, STATUS_REGISTERS_V026,
                                         Register, RegisterTable, default_register_table)
from nabi_model.errors import NabiError

T = default_register_table()
READS = [T.status(n) for n in ("present_position", "present_velocity", "present_iq")]
WRITES = [T.status("goal_position"), T.status("goal_iq")]


def test_check_vector_write_goal_position():
    pkt = bp.encode_write(2, [(T.status("goal_position"), 11.0)])
    assert pkt == bytes.fromhex("FF FF 02 07 03 05 00 00 30 41 7D")


def test_check_vector_bulk_read():
    bulk = bp.BulkExchange([1, 2], [T.status("present_position"), T.status("present_velocity")],
                           [])
    assert bulk.encode() == bytes.fromhex("FF FF FE 08 12 02 20 09 08 01 02 B1")
    assert bulk.reply_length == 2 * (4 * 2 + 6)


def test_checksum_definition():
    body = bytes.fromhex("02 07 03 05 00 00 30 41")
    assert bp.checksum(body) == 255 - sum(body) % 256 == 0x7D


def test_register_table_is_data_and_complete():
    assert len({r.address for r in CONFIG_REGISTERS_V026}) == len(CONFIG_REGISTERS_V026)
    assert T.config("watchdog_timeout").address == 0x1A
    assert T.config("watchdog_timeout").unit == "us"
    assert T.status("present_position").read_only
    assert T.at("status", 0x05).name == "goal_position"
    with pytest.raises(KeyError, match="no_such"):
        T.status("no_such")
    with pytest.raises(ValueError):
        RegisterTable([Register("a", 1, "status", "f32"), Register("b", 1, "status", "f32")])
    # another firmware revision is another table, same code
    old = RegisterTable([Register("watchdog_timeout", 0x13, "config", "u32", "us", False, 0,
                                  1e7)] + list(STATUS_REGISTERS_V026))
    assert bp.encode_write(1, [(old.config("watchdog_timeout"), 1000)])[5] == 0x13


def test_register_check_refuses_bad_values():
    with pytest.raises(ValueError, match="read-only"):
        T.status("present_iq").check(1.0)
    with pytest.raises(ValueError, match="finite"):
        T.status("goal_iq").check(math.nan)
    with pytest.raises(ValueError, match="outside"):
        T.config("watchdog_timeout").check(20_000_000)
    with pytest.raises(ValueError, match="integer"):
        T.config("mode").check(1.5)
    assert T.config("mode").check(3.0) == 3


def test_ping_read_write_save_encode():
    assert bp.encode_ping(1) == bytes.fromhex("FF FF 01 02 01") + bytes([0xFF - 4])
    pkt = bp.encode_read(3, [T.status("present_position"), T.status("present_iq")])
    assert pkt[4] == bp.Instruction.READ_STAT and pkt[5:7] == b"\x09\x07"
    assert bp.encode_read(3, [T.config("mode")])[4] == bp.Instruction.READ_CFG
    w = bp.encode_write(1, [(T.config("watchdog_timeout"), 5000)])
    assert w[4] == bp.Instruction.WRITE_CFG and struct.unpack("<I", w[6:10]) == (5000,)
    assert bp.encode_save_config(4)[4] == bp.Instruction.SAVE_CFG
    with pytest.raises(ValueError):
        bp.encode_read(1, [T.status("present_iq"), T.config("mode")])
    with pytest.raises(ValueError):
        bp.encode_ping(253)


def test_decode_packet_round_trip_and_errors():
    pkt = bp.encode_packet(7, 0x80, struct.pack("<ff", 1.5, -2.0))
    frame = bp.decode_packet(pkt)
    assert frame == bp.BearFrame(7, 0x80, struct.pack("<ff", 1.5, -2.0))
    assert frame.to_bytes() == pkt
    assert bp.decode_read_reply(frame, 7, [T.status("present_position"),
                                           T.status("present_iq")]) == (1.5, -2.0)
    bad = bytearray(pkt)
    bad[6] ^= 0x10
    with pytest.raises(bp.BearChecksumError) as e:
        bp.decode_packet(bytes(bad))
    assert e.value.data == bytes(bad) and isinstance(e.value, NabiError)
    with pytest.raises(bp.BearTruncatedError):
        bp.decode_packet(pkt[:-2])
    with pytest.raises(bp.BearLengthError):
        bp.decode_packet(pkt + b"\x00")
    with pytest.raises(bp.BearGarbageError):
        bp.decode_packet(b"\x00" + pkt[1:])
    with pytest.raises(bp.BearIdError):
        bp.decode_read_reply(frame, 6, [T.status("present_position"), T.status("present_iq")])
    with pytest.raises(bp.BearLengthError):
        bp.decode_read_reply(frame, 7, [T.status("present_position")])


def test_error_byte_flags():
    assert bp.decode_error_byte(0x80) == bp.ErrorFlags.NONE
    flags = bp.decode_error_byte(0x80 | 0x08 | 0x01)
    assert flags == bp.ErrorFlags.WATCHDOG | bp.ErrorFlags.COMMUNICATION
    assert flags & bp.FAULT_FLAGS == bp.ErrorFlags.WATCHDOG
    assert flags & bp.WARNING_FLAGS == bp.ErrorFlags.COMMUNICATION
    with pytest.raises(bp.BearStatusByteError) as e:
        bp.decode_error_byte(0x08)
    assert e.value.data == b"\x08"


def _replies(bulk, ids, values, err=0x80):
    return b"".join(bulk.encode_reply(i, v, err) for i, v in zip(ids, values))


def test_bulk_round_trip():
    bulk = bp.BulkExchange([1, 2, 3], READS, WRITES)
    req = bulk.encode([0.1, 0.2, 0.3], [1.0, -1.0, 0.5])
    # FF FF, ID LEN INST, M, R|W, 3 read + 2 write addresses, 3 x (ID + 2 x 4), CHK
    assert len(req) == bulk.request_length == 2 + 3 + 2 + 3 + 2 + 3 * (1 + 8) + 1
    frame = bp.decode_packet(req)
    fields = bp.decode_bulk_request(frame)
    assert frame.id == bp.BROADCAST_ID and frame.code == bp.Instruction.BULK_COMM
    assert fields.read_addresses == (0x09, 0x08, 0x07) and fields.write_addresses == (5, 3)
    assert fields.ids == (1, 2, 3)
    assert struct.unpack("<f", fields.writes[2][1]) == (0.5,)
    # LEN = 2 + R + W + M(1 + 4W) + 2
    assert req[3] == 2 + 3 + 2 + 3 * 9 + 2
    vals = [(1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0)]
    cols, errs = bulk.decode(_replies(bulk, [1, 2, 3], vals))
    assert cols == ((1.0, 4.0, 7.0), (2.0, 5.0, 8.0), (3.0, 6.0, 9.0))
    assert errs == (0x80, 0x80, 0x80)


def test_bulk_encode_rejects_bad_goals():
    bulk = bp.BulkExchange([1, 2, 3], READS, WRITES)
    with pytest.raises(ValueError, match="non-finite"):
        bulk.encode([0.0, math.nan, 0.0], [0.0] * 3)
    with pytest.raises(ValueError, match="non-finite"):
        bulk.encode([0.0] * 3, [math.inf, 0.0, 0.0])
    with pytest.raises(ValueError):
        bulk.encode([0.0] * 2, [0.0] * 3)
    with pytest.raises(ValueError):
        bulk.encode([0.0] * 3)
    with pytest.raises(ValueError):
        bulk.encode([1e39] * 3, [0.0] * 3)
    with pytest.raises(ValueError, match="read-only"):
        bp.BulkExchange([1], READS, [T.status("present_iq")])
    with pytest.raises(ValueError, match="status registers only"):
        bp.BulkExchange([1], [T.config("mode")], [])
    with pytest.raises(ValueError, match="duplicate"):
        bp.BulkExchange([1, 1], READS, [])
    # the layout is reused: a good encode after a refused one is still right
    assert bp.decode_packet(bulk.encode([0.0] * 3, [0.0] * 3))


def test_bulk_decode_fast_path_refuses_and_parse_names_the_fault():
    bulk = bp.BulkExchange([1, 2, 3], READS, WRITES)
    vals = [(1.0, 2.0, 3.0)] * 3
    good = _replies(bulk, [1, 2, 3], vals)
    # bad checksum in the second reply
    bad = bytearray(good)
    bad[bulk.frame_length + 6] ^= 0x40
    assert bulk.decode(bytes(bad)) is None
    res = bulk.parse(bytes(bad))
    assert set(res.values) == {1, 3} and res.missing_ids == (2,)
    assert isinstance(res.errors[0], bp.BearChecksumError)
    # wrong ID
    wrong = _replies(bulk, [1, 9, 3], vals)
    assert bulk.decode(wrong) is None
    res = bulk.parse(wrong)
    assert isinstance(res.errors[0], bp.BearIdError) and res.errors[0].received_id == 9
    assert res.missing_ids == (2,)
    # truncated: the last reply cut short
    res = bulk.parse(good[:-4])
    assert isinstance(res.errors[-1], bp.BearTruncatedError) and res.missing_ids == (3,)
    # wrong length (a valid packet with one register too few)
    short = bulk.encode_reply(1, vals[0]) + bp.encode_packet(2, 0x80, b"\0" * 8) + \
        bulk.encode_reply(3, vals[0])
    res = bulk.parse(short)
    assert any(isinstance(e, bp.BearLengthError) for e in res.errors)
    assert res.missing_ids == (2,)
    # error byte without bit 7
    nob7 = bulk.encode_reply(1, vals[0], 0x08) + good[bulk.frame_length:]
    assert bulk.decode(nob7) is None
    res = bulk.parse(nob7)
    assert isinstance(res.errors[0], bp.BearStatusByteError)
    # out of order is salvaged by ID
    swapped = _replies(bulk, [2, 1, 3], vals)
    assert bulk.decode(swapped) is None
    assert bulk.parse(swapped).missing_ids == ()
    # duplicate
    dup = _replies(bulk, [1, 1, 3], vals)
    res = bulk.parse(dup)
    assert isinstance(res.errors[0], bp.BearIdError) and res.missing_ids == (2,)


def test_stream_parser_chunking_and_resync():
    bulk = bp.BulkExchange([1, 2, 3], READS, [])
    frames = [bulk.encode_reply(i, (float(i), 0.5, -0.5)) for i in (1, 2, 3)]
    stream = b"\x00\x13\xff" + frames[0] + b"garbage" + frames[1] + b"\xff" + frames[2]
    for chunk in (1, 2, 3, 7, len(stream)):
        p = bp.BearStreamParser()
        events = []
        for k in range(0, len(stream), chunk):
            events += p.feed(stream[k:k + chunk])
        events += p.flush()
        got = bp.iter_frames(events)
        assert [f.id for f in got] == [1, 2, 3]
        errs = [e for e in events if isinstance(e, bp.BearProtocolError)]
        assert all(isinstance(e, bp.BearGarbageError) for e in errs)
        # every byte accounted for exactly once
        assert sum(len(e.data) for e in errs) + sum(len(f) for f in frames) == len(stream)


def test_stream_parser_header_run_and_bad_len():
    f = bp.encode_packet(1, 0x80, b"\x01\x02\x03\x04")
    p = bp.BearStreamParser(max_length=6)
    ev = p.feed(b"\xff\xff\xff" + f)
    assert bp.iter_frames(ev) == [bp.BearFrame(1, 0x80, b"\x01\x02\x03\x04")]
    ev = p.feed(b"\xff\xff\x01\x40\x80" + f)  # LEN 0x40 > max_length
    assert isinstance(ev[0], bp.BearLengthError) and bp.iter_frames(ev)[0].id == 1
    ev = p.feed(b"\xff\xff\x01\x01" + f)  # LEN 1 < 2
    assert isinstance(ev[0], bp.BearLengthError) and len(bp.iter_frames(ev)) == 1


def test_stream_parser_dropped_byte_costs_one_frame():
    f1 = bp.encode_packet(1, 0x80, struct.pack("<fff", 1, 2, 3))
    f2 = bp.encode_packet(2, 0x80, struct.pack("<fff", 4, 5, 6))
    damaged = f1[:8] + f1[9:]  # one byte lost: LEN now reaches into f2
    p = bp.BearStreamParser()
    ev = p.feed(damaged + f2) + p.flush()
    assert [f.id for f in bp.iter_frames(ev)] == [2]
    assert isinstance(ev[0], bp.BearTruncatedError)


def test_stream_parser_holds_partial_frame_then_flush():
    f = bp.encode_packet(1, 0x80, b"\x00" * 12)
    p = bp.BearStreamParser()
    assert p.feed(f[:5]) == [] and p.pending == 5
    assert p.feed(f[5:]) == [bp.BearFrame(1, 0x80, b"\x00" * 12)]
    assert p.feed(f[:9]) == []
    (e,) = p.flush()
    assert isinstance(e, bp.BearTruncatedError) and e.data == f[:9] and p.pending == 0


def test_ping_reply_versions():
    frame = bp.BearFrame(3, 0x80, struct.pack("<II", 0x206, 4))
    assert bp.decode_ping_reply(frame, 3).versions == (0x206, 4)


def test_write_layout_matches_encode_write():
    regs = [T.config("p_gain_force"), T.config("d_gain_force")]
    layout = bp.WriteLayout([1, 2, 3], regs)
    out = layout.encode([1.0, 2.0, 3.0], [0.1, 0.2, 0.3])
    expected = b"".join(bp.encode_write(i, [(regs[0], p), (regs[1], d)])
                        for i, p, d in ((1, 1.0, 0.1), (2, 2.0, 0.2), (3, 3.0, 0.3)))
    assert out == expected
    for bad in ([1.0, math.nan, 3.0], [1.0, -1.0, 3.0], [1.0, math.inf, 1.0]):
        with pytest.raises(ValueError):
            layout.encode(bad, [0.1, 0.2, 0.3])
    with pytest.raises(ValueError):
        layout.encode([1.0, 2.0], [0.1, 0.2, 0.3])
    wd = bp.WriteLayout([4], [T.config("watchdog_timeout")])
    assert wd.encode([5000]) == bp.encode_write(4, [(T.config("watchdog_timeout"), 5000)])
    with pytest.raises(ValueError):
        wd.encode([20_000_000])
