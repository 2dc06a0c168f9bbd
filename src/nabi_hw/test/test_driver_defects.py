"""Regression tests of driver defects, each failing on the code before its fix: a write that
waited for room taken for a lost port; replies pushed out of the read by a stray byte; the
error byte of single reads dropped; timeouts counted for replies that did arrive; a read of a
disconnected IMU that did not wait. Byte-exact scenarios use the ScriptedTransport answered by
the emulator's model, the rest the pty emulators; every wait is on a condition, a duration is
only ever asserted as a lower bound."""
import fcntl
import os
import struct
import termios
import threading
import time

import pytest

from nabi_hw.core import bear_protocol as bp
from nabi_hw.drivers.bear_bus import BearBus
from nabi_hw.drivers.transport import ScriptedTransport, TransportError
from nabi_hw.drivers.vn100 import Vn100
from nabi_hw.emulators.bear import BearBusModel, BearEmulator
from nabi_hw.emulators.pty_server import FaultConfig
from nabi_hw.emulators.vn100 import Vn100Emulator

pytestmark = pytest.mark.timeout(60)
IDS = (1, 2, 3)
ZERO = (0.0, 0.0, 0.0)


def wait_until(condition, what, timeout_s=20.0):
    """Call ``condition`` until it is true; the timeout only catches a hang."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"


class Responder:
    """Answers requests with the emulator model's replies, passed through ``mangle(replies)``
    (one bytes object per status packet, in bus order) to make a byte-exact fault."""

    def __init__(self, ids=IDS):
        self.model = BearBusModel(ids, now_s=0.0)
        self.parser = bp.BearStreamParser()
        self.mangle = None

    def __call__(self, request: bytes) -> bytes:
        replies = []
        for ev in self.parser.feed(request):
            if isinstance(ev, bp.BearFrame):
                replies += self.model.handle(ev, 0.0)
        if replies and self.mangle is not None:
            return self.mangle(replies)
        return b"".join(replies)


def scripted_bus(**kw):
    resp = Responder()
    bus = BearBus("/dev/scripted", IDS, transport_factory=lambda path, baud, timeout_s:
                  ScriptedTransport(resp, path), **kw)
    bus.open()
    return bus, resp


# ------------------------------------------------------------------------- 1. late writes

N_TTY_CAPACITY = 4095
"""Bytes the reading side's line discipline buffers (Linux N_TTY_BUF_SIZE - 1, raw mode)."""


def top_up(fd: int) -> int:
    """Write zeros until the kernel takes no more; the emulator takes them for line noise."""
    total = 0
    chunk = 4096
    while chunk:  # the kernel's buffers fill in blocks: a smaller write may still fit
        try:
            total += os.write(fd, bytes(chunk))
        except BlockingIOError:
            chunk //= 2
    return total


def fill_output_buffer(emu) -> None:
    """Fill the pty of a paused emulator (its lock held) until a writer has to wait. The
    kernel moves bytes on to the reading side's line discipline in the background, which
    frees room once; so top up until that buffer is full too."""
    def reader_side_full() -> bool:
        top_up(fd)
        queued = fcntl.ioctl(emu.link.master_fd, termios.FIONREAD, b"\0" * 4)
        return struct.unpack("i", queued)[0] >= N_TTY_CAPACITY

    fd = os.open(emu.link_path, os.O_WRONLY | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        wait_until(reader_side_full, "the emulator's side of the pty to fill")
        top_up(fd)
    finally:
        os.close(fd)


def cycle_in_thread(bus):
    out = {}
    thread = threading.Thread(target=lambda: out.update(reading=bus.cycle(ZERO, ZERO)))
    return thread, out


def test_write_that_waits_past_the_write_timeout_is_late_not_a_lost_port(link_path):
    # reply timeout 5 ms: pyserial's write timeout was max(0.05, 10 x 5 ms) = 50 ms
    with BearEmulator(link_path, IDS) as emu:
        with BearBus(link_path, IDS, reply_timeout_s=0.005) as bus:
            wait_until(lambda: bus.cycle(ZERO, ZERO).all_fresh, "a first exchange")
            thread, out = cycle_in_thread(bus)
            with emu.lock:  # the emulator reads nothing while this is held
                fill_output_buffer(emu)
                t0 = time.monotonic()
                thread.start()
                # the line stays full for at least twice the old write timeout
                while thread.is_alive() and time.monotonic() < t0 + 0.1:
                    thread.join(0.01)
            thread.join(20.0)
            assert not thread.is_alive()
            s = bus.statistics()
            assert out["reading"].connected and bus.connected
            assert s.disconnects == 0 and s.reconnects == 0
            assert s.late_writes == 1
            wait_until(lambda: bus.cycle(ZERO, ZERO).all_fresh, "exchanges after the stall")
            assert bus.statistics().disconnects == 0


def test_line_that_never_drains_and_a_dead_port_are_lost_ports(link_path):
    with BearEmulator(link_path, IDS) as emu:
        with BearBus(link_path, IDS, reply_timeout_s=0.005, reconnect_min_s=0.01,
                     reconnect_max_s=0.05) as bus:
            wait_until(lambda: bus.cycle(ZERO, ZERO).all_fresh, "a first exchange")
            thread, out = cycle_in_thread(bus)
            with emu.lock:  # paused until the driver gives the port up: the cycle still ends
                fill_output_buffer(emu)
                thread.start()
                thread.join(20.0)
            assert not thread.is_alive()
            assert not out["reading"].connected and bus.statistics().disconnects == 1
            wait_until(lambda: bus.cycle(ZERO, ZERO).all_fresh, "the reconnection")
            emu.unplug()  # EIO on the next write
            with pytest.raises(TransportError):
                bus.write(1, {"goal_iq": 0.0})
            assert not bus.connected and bus.statistics().disconnects == 2


# ------------------------------------------------------------------------- 2. stray bytes

@pytest.mark.parametrize("stray", [b"\x00", b"\xff"])
def test_stray_byte_before_the_replies_leaves_every_actuator_fresh(stray):
    bus, resp = scripted_bus(retries=1)
    resp.mangle = lambda replies: stray + b"".join(replies)
    readings = [bus.cycle(ZERO, ZERO) for _ in range(500)]
    assert sum(r.all_fresh for r in readings) == 500
    s = bus.statistics()
    assert s.complete_cycles == 500 and s.garbage_bytes == 500
    assert s.timeouts == 0 and s.truncated == 0 and s.retries == 0
    polled = bus.poll(["torque_enable", "input_voltage"])
    assert all(v is not None for v in polled.values())
    assert bus.statistics().garbage_bytes == 501


def test_stray_byte_before_the_replies_over_a_pty(link_path):
    with BearEmulator(link_path, IDS) as emu:
        with emu.lock:
            emu.stray_prefix = b"\x00"
        # a reply timeout no loaded machine reaches: nothing may come late
        with BearBus(link_path, IDS, reply_timeout_s=1.0) as bus:
            readings = [bus.cycle(ZERO, ZERO) for _ in range(300)]
            s = bus.statistics()
    assert sum(r.all_fresh for r in readings) == 300
    assert s.garbage_bytes == 300 and s.timeouts == 0 and s.truncated == 0 and s.retries == 0


# ------------------------------------------------------------------------- 3. error byte

def test_single_register_read_surfaces_the_error_byte():
    bus, resp = scripted_bus()
    resp.model.actuators[2].flags |= bp.ErrorFlags.HARDWARE
    reply = bus.read_with_error(2, ["torque_enable"])
    assert reply.values == (0,)
    assert reply.error_byte == 0x80 | bp.ErrorFlags.HARDWARE
    assert reply.error_flags == bp.ErrorFlags.HARDWARE
    assert bus.read(2, ["torque_enable"]) == (0,)  # read() still returns the values alone
    # the bus remembers it as the actuator's last error byte, also for readings without a reply
    assert bus.last_error_byte(2) == 0x80 | bp.ErrorFlags.HARDWARE
    assert bus.last_error_byte(1) == 0  # nothing received from it yet
    assert bus.ping([1])[1] is not None and bus.last_error_byte(1) == 0x80
    resp.mangle = lambda replies: replies[0] + replies[2]  # actuator 2 silent
    r = bus.cycle(ZERO, ZERO)
    assert r.fresh == (True, False, True) and r.error_flags(1) == bp.ErrorFlags.HARDWARE
    resp.mangle = None
    resp.model.actuators[3].flags |= bp.ErrorFlags.HARDWARE
    assert bus.poll(["torque_enable"])[3] == (0,)  # a status poll's replies count too
    assert bus.last_error_byte(3) == 0x80 | bp.ErrorFlags.HARDWARE


# ------------------------------------------------------------------------- 4. timeouts

def flip(packet: bytes, index: int, mask: int = 0x01) -> bytes:
    b = bytearray(packet)
    b[index] ^= mask
    return bytes(b)


def with_id(packet: bytes, new_id: int) -> bytes:
    frame = bp.decode_packet(packet)
    return bp.encode_packet(new_id, frame.code, frame.data)


SCENARIOS = {
    # name: (mangle, counters it must move by exactly one or the byte count, else nothing)
    "checksum": (lambda r: r[0] + flip(r[1], 7) + r[2], {"checksum_errors": 1}),
    "cut short": (lambda r: r[0] + r[1] + r[2][:-5], {"truncated": 1}),
    "wrong id": (lambda r: r[0] + with_id(r[1], 9) + r[2], {"id_errors": 1}),
    "length": (lambda r: r[0] + r[1] + flip(r[2], 3, 0x40), {"length_errors": 1}),
    "status byte": (lambda r: r[0] + bp.encode_packet(2, 0x00, bp.decode_packet(r[1]).data)
                    + r[2], {"status_byte_errors": 1}),
    "header destroyed": (lambda r: flip(r[0], 0, 0x80) + r[1] + r[2],
                         {"garbage_bytes": 18}),
    "dropped": (lambda r: r[0] + r[1], {"timeouts": 1}),
    "stray byte and dropped": (lambda r: b"\x00" + r[0] + r[1], {"timeouts": 1,
                                                                 "garbage_bytes": 1}),
}
DAMAGE = ("checksum_errors", "length_errors", "id_errors", "truncated", "status_byte_errors")
COUNTERS = ("timeouts", "garbage_bytes") + DAMAGE


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_each_fault_is_counted_only_in_its_own_counter(name):
    mangle, expected = SCENARIOS[name]
    bus, resp = scripted_bus(retries=0)
    assert bus.cycle(ZERO, ZERO).all_fresh
    resp.mangle = mangle
    r = bus.cycle(ZERO, ZERO)
    assert not r.all_fresh
    s = bus.statistics()
    assert {k: getattr(s, k) for k in COUNTERS} == {k: expected.get(k, 0) for k in COUNTERS}


def test_damage_in_a_retry_is_counted_too():
    bus, resp = scripted_bus(retries=1)
    assert bus.cycle(ZERO, ZERO).all_fresh
    victims = [0, 1]  # actuator 1's reply corrupt in the first try, actuator 2's in the retry

    def corrupt_one(replies):
        k = victims.pop(0) if victims else None
        return b"".join(flip(p, 7) if i == k else p for i, p in enumerate(replies))

    resp.mangle = corrupt_one
    assert bus.cycle(ZERO, ZERO).all_fresh  # each reply arrived valid in one of the tries
    s = bus.statistics()
    assert s.checksum_errors == 2 and s.retries == 1 and s.timeouts == 0


def test_single_read_with_a_corrupt_reply_is_not_a_timeout():
    bus, resp = scripted_bus(retries=1)
    resp.mangle = lambda r: flip(r[0], 6)
    with pytest.raises(bp.BearTimeoutError, match="no valid reply.*checksum"):
        bus.read(2, ["torque_enable"])
    s = bus.statistics()
    assert s.checksum_errors == 2 and s.timeouts == 0  # two tries, both answered corrupt
    resp.mangle = lambda r: b""
    with pytest.raises(bp.BearTimeoutError, match="no reply"):
        bus.read(2, ["torque_enable"])
    assert bus.statistics().timeouts == 2


def test_corrupted_replies_on_a_pty_are_not_timeouts(link_path):
    faults = FaultConfig(corrupt_probability=0.05, seed=11)
    # no drops, no late replies, and a reply timeout no loaded machine reaches: whatever is
    # wrong arrived corrupt, nothing failed to arrive
    with BearEmulator(link_path, IDS, faults=faults) as emu:
        with BearBus(link_path, IDS, reply_timeout_s=1.0, retries=1) as bus:
            for _ in range(300):
                corrupted = emu.fault_counts()["corrupted"]
                before = bus.statistics()
                assert bus.cycle(ZERO, ZERO).connected
                corrupted = emu.fault_counts()["corrupted"] - corrupted
                s = bus.statistics()
                damaged = sum(getattr(s, k) - getattr(before, k) for k in DAMAGE)
                noise = s.garbage_bytes - before.garbage_bytes
                # each corrupted reply shows up once: as a damaged packet or, its header hit,
                # as a reply's worth of noise (a shortened LEN leaves a few bytes of noise)
                assert damaged <= corrupted <= damaged + noise // 18
                assert s.timeouts == 0
        assert emu.internal_errors == []
        assert emu.fault_counts()["corrupted"] > 0 and s.checksum_errors > 0


# ------------------------------------------------------------------------- 5. IMU waits

def test_disconnected_imu_read_waits_and_still_reconnects(link_path):
    read_timeout_s = 0.05
    with Vn100Emulator(link_path) as emu:
        imu = Vn100(link_path, baudrate=921600, read_timeout_s=read_timeout_s,
                    reconnect_min_s=0.01, reconnect_max_s=0.02)
        imu.open()
        try:
            wait_until(lambda: imu.read(), "samples")
            emu.unplug()
            wait_until(lambda: imu.read() == [] and not imu.connected,
                       "the driver to notice the unplug")
            for _ in range(5):  # through several back-off periods
                t0 = time.monotonic()
                assert imu.read() == []
                assert time.monotonic() - t0 >= read_timeout_s
            s = imu.statistics()
            assert s.reconnect_failures >= 1  # it kept trying while it waited
            emu.replug()
            wait_until(lambda: imu.read(), "samples after the replug")
            assert imu.statistics().reconnects == 1
        finally:
            imu.close()
