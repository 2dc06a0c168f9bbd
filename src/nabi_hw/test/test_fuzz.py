"""Fuzz both stream parsers with random and mutated frames: no exception escapes, no hang.

NABI_FUZZ_FRAMES sets the total number of frames (split between the two parsers; default
100000, the CI floor). NABI_FUZZ_SEED changes the seed. Each test has a hard timeout.
"""
import os
import random
import struct

import numpy as np
import pytest

from nabi_hw.core import bear_protocol as bp
from nabi_hw.core import vn100_protocol as vn
from nabi_hw.core.bear_registers import default_register_table
from nabi_hw.emulators.bear import BearBusModel

TOTAL = int(os.environ.get("NABI_FUZZ_FRAMES", "100000"))
SEED = int(os.environ.get("NABI_FUZZ_SEED", "12345"))
PER_PARSER = max(1, TOTAL // 2)
TIMEOUT_S = max(120, PER_PARSER // 1000)


def mutate(rng: random.Random, frame: bytes) -> bytes:
    """One random damage of a frame (or none)."""
    k = rng.randrange(9)
    b = bytearray(frame)
    if k == 0 and b:  # bit flip
        b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
    elif k == 1 and b:  # byte replaced
        b[rng.randrange(len(b))] = rng.getrandbits(8)
    elif k == 2 and b:  # byte dropped
        del b[rng.randrange(len(b))]
    elif k == 3:  # byte inserted
        b.insert(rng.randrange(len(b) + 1), rng.getrandbits(8))
    elif k == 4 and b:  # truncated
        del b[rng.randrange(len(b)):]
    elif k == 5:  # pure noise
        return rng.randbytes(rng.randrange(1, 64))
    elif k == 6:  # noise before
        return rng.randbytes(rng.randrange(1, 16)) + frame
    # 7, 8: intact
    return bytes(b)


def chunks(rng: random.Random, data: bytes):
    i = 0
    while i < len(data):
        n = rng.choice((1, 2, 5, 17, 64, 300))
        yield data[i:i + n]
        i += n


def random_bear_frame(rng: random.Random) -> bytes:
    kind = rng.randrange(4)
    if kind == 0:  # status reply
        return bp.encode_packet(rng.randrange(253), 0x80 | rng.getrandbits(7),
                                rng.randbytes(4 * rng.randrange(0, 16)))
    if kind == 1:  # bulk request
        m, r, w = rng.randrange(1, 7), rng.randrange(0, 16), rng.randrange(0, 4)
        body = bytes((m, (r << 4) | w)) + rng.randbytes(r + w)
        for _ in range(m):
            body += bytes((rng.randrange(253),)) + rng.randbytes(4 * w)
        return bp.encode_packet(bp.BROADCAST_ID, bp.Instruction.BULK_COMM, body)
    if kind == 2:  # other instruction
        return bp.encode_packet(rng.randrange(253), rng.choice(list(bp.Instruction)),
                                rng.randbytes(rng.randrange(0, 30)))
    return bp.encode_packet(rng.randrange(253), rng.getrandbits(8), rng.randbytes(
        rng.randrange(0, 120)))


@pytest.mark.timeout(TIMEOUT_S)
def test_fuzz_bear_stream_parser_and_consumers():
    rng = random.Random(SEED)
    t = default_register_table()
    bulk = bp.BulkExchange([1, 2, 3], [t.status("present_position"), t.status("present_velocity"),
                                       t.status("present_iq")], [t.status("goal_position")])
    model = BearBusModel([1, 2, 3])
    parser = bp.BearStreamParser()
    fed = accounted = frames_out = 0
    batch = bytearray()
    for n in range(PER_PARSER):
        frame = random_bear_frame(rng)
        batch += mutate(rng, frame)
        if len(batch) < 512 and n != PER_PARSER - 1:
            continue
        data = bytes(batch)
        batch.clear()
        fed += len(data)
        events = []
        for c in chunks(rng, data):
            events += parser.feed(c)
        if rng.random() < 0.1 or n == PER_PARSER - 1:
            events += parser.flush()
        for ev in events:
            if isinstance(ev, bp.BearFrame):
                frames_out += 1
                accounted += 6 + len(ev.data)
                # consumers of frames must not raise either
                model.handle(ev, now_s=n * 1e-4)
                if ev.code == bp.Instruction.BULK_COMM:
                    try:
                        bp.decode_bulk_request(ev)
                    except bp.BearProtocolError:
                        pass
            else:
                assert isinstance(ev, bp.BearProtocolError), ev
                assert ev.data, "every error carries its bytes"
                accounted += len(ev.data)
        # the bulk decoders take any bytes
        bulk.decode(data[:bulk.reply_length])
        res = bulk.parse(data[:200])
        assert len(res.missing_ids) + len(res.values) == 3
        # a parser never holds more than one frame's worth of undecided bytes
        assert parser.pending < 260
    assert parser.pending == 0
    assert accounted == fed, "every byte ends up in exactly one frame or error"
    assert frames_out > PER_PARSER // 4


@pytest.mark.timeout(TIMEOUT_S)
def test_fuzz_bear_intact_frames_always_recovered():
    rng = random.Random(SEED + 1)
    parser = bp.BearStreamParser()
    frames = [random_bear_frame(rng) for _ in range(2000)]
    noise = [bytes(b for b in rng.randbytes(rng.randrange(0, 8)) if b != 0xFF) for _ in frames]
    stream = b"".join(n + f for n, f in zip(noise, frames))
    events = []
    for c in chunks(rng, stream):
        events += parser.feed(c)
    events += parser.flush()
    assert [f.to_bytes() for f in bp.iter_frames(events)] == frames


def random_vn_frame(rng: random.Random, table: vn.BinaryFieldTable) -> bytes:
    if rng.random() < 0.75:
        fields = [f.name for f in vn.COMMON_GROUP_FIELDS if rng.random() < 0.35] or ["Accel"]
        groups, masks = table.masks_for(fields)
        layout = vn.BinaryLayout(groups, masks, table)
        body = layout.encode({})  # zeros, then random payload with a correct CRC
        payload = rng.randbytes(layout.payload_length)
        raw = body[:layout.header_length] + payload
        return raw + struct.pack(">H", vn.crc16_xmodem(raw[1:]))
    cmd = rng.choice(["RRG", "WRG", "YMR", "ERR", "QTN", "WNV"])
    fields = [str(rng.randrange(-1000, 100000)) for _ in range(rng.randrange(0, 12))]
    if cmd == "ERR":
        fields = [f"{rng.randrange(256):02X}"]
    return vn.encode_command(cmd, *fields)


@pytest.mark.timeout(TIMEOUT_S)
def test_fuzz_vn100_stream_parser():
    rng = random.Random(SEED + 2)
    table = vn.BinaryFieldTable()
    parser = vn.Vn100StreamParser()
    allowed = (vn.Vn100Sample, vn.AsciiMessage, vn.Vn100DeviceError, vn.Vn100ProtocolError)
    good = 0
    batch = bytearray()
    for n in range(PER_PARSER):
        batch += mutate(rng, random_vn_frame(rng, table))
        if len(batch) < 512 and n != PER_PARSER - 1:
            continue
        data = bytes(batch)
        batch.clear()
        events = []
        for c in chunks(rng, data):
            events += parser.feed(c)
        if rng.random() < 0.1 or n == PER_PARSER - 1:
            events += parser.flush()
        for ev in events:
            assert isinstance(ev, allowed), ev
            if isinstance(ev, vn.Vn100ProtocolError):
                assert ev.data
            else:
                good += 1
            if isinstance(ev, vn.Vn100Sample):
                with np.errstate(all="ignore"):
                    vn.to_enu_flu(ev)  # random payloads: NaN, inf, zero quaternions
        assert parser.pending <= max(vn.MAX_ASCII_LENGTH, 400) + 2
        try:  # the one-line parser takes any bytes
            vn.parse_ascii(data[:80])
        except vn.Vn100ProtocolError:
            pass
    assert parser.pending == 0
    assert good > PER_PARSER // 4


@pytest.mark.timeout(TIMEOUT_S)
def test_fuzz_vn100_intact_frames_always_recovered():
    rng = random.Random(SEED + 3)
    table = vn.BinaryFieldTable()
    frames = [random_vn_frame(rng, table) for _ in range(2000)]
    noise = [bytes(b for b in rng.randbytes(rng.randrange(0, 8)) if b not in (0xFA, 0x24))
             for _ in frames]
    parser = vn.Vn100StreamParser()
    events = []
    for c in chunks(rng, b"".join(n + f for n, f in zip(noise, frames))):
        events += parser.feed(c)
    events += parser.flush()
    good = [e for e in events if not isinstance(e, vn.Vn100ProtocolError)]
    assert len(good) == len(frames)
