"""Vn100 driver against the VN-100 emulator over real ptys: baud negotiation, register 75,
timestamped samples at 400/800 Hz, typed $VNERR, unplug/replug, corrupted traffic, the CLI."""
import os
import signal
import time

import pytest

from nabi_hw.core import vn100_protocol as vn
from nabi_hw.drivers.transport import PortUnavailableError
from nabi_hw.drivers.vn100 import Vn100
from nabi_hw.emulators.pty_server import FaultConfig
from nabi_hw.emulators.vn100 import Motion, Vn100Emulator, Vn100Model

from emulator_process import emulator_process

pytestmark = pytest.mark.timeout(60)


def collect(imu, duration_s):
    out = []
    t_end = time.monotonic() + duration_s
    while time.monotonic() < t_end:
        out += imu.read()
    return out


def test_negotiates_configures_and_streams_400_hz(link_path):
    model = Vn100Model(time.monotonic(), Motion(ypr0_deg=(90.0, 0.0, 0.0)))  # heading east
    with Vn100Emulator(link_path, model=model) as emu:
        with Vn100(link_path, baudrate=460800, output=vn.BinaryOutputConfig(rate_hz=400)) as imu:
            assert emu.model.baud == 460800 and imu.baudrate == 460800  # from 115200
            regs = emu.model.registers
            assert regs[75] == ["1", "2", "01", "0131"] and regs[6] == ["0"]
            samples = collect(imu, 0.6)
            s = imu.statistics()
    assert len(samples) > 120  # 400 Hz for 0.6 s, with slack for a loaded machine
    stamps = [x.host_time_ns for x in samples]
    sensor = [x.time_startup_ns for x in samples]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    steps = [b - a for a, b in zip(sensor, sensor[1:])]
    assert min(steps) == pytest.approx(2_500_000, rel=0.01)  # 800 Hz / 2
    assert s.crc_errors == 0 and s.clock_offset_ns is not None
    r = vn.to_enu_flu(samples[-1])
    assert r.orientation_xyzw == pytest.approx([0, 0, 0, 1], abs=1e-6)  # east = ENU yaw 0
    assert r.linear_acceleration_m_per_s2 == pytest.approx([0, 0, 9.80665], abs=1e-4)


def test_800_hz_at_921600(link_path):
    with Vn100Emulator(link_path):
        with Vn100(link_path, baudrate=921600,
                   output=vn.BinaryOutputConfig(rate_hz=800)) as imu:
            samples = collect(imu, 0.5)
    steps = [b.time_startup_ns - a.time_startup_ns for a, b in zip(samples, samples[1:])]
    assert len(samples) > 200 and min(steps) == pytest.approx(1_250_000, rel=0.01)


def test_insufficient_baud_is_refused_before_opening(link_dir):
    with pytest.raises(vn.InsufficientBaudError, match="921600"):
        Vn100(os.path.join(link_dir, "none"), baudrate=230400,
              output=vn.BinaryOutputConfig(rate_hz=800))


def test_missing_port_fails_fast(link_dir):
    imu = Vn100(os.path.join(link_dir, "none"))
    with pytest.raises(PortUnavailableError, match="none"):
        imu.open()
    assert imu.read() == []


def test_device_error_is_typed(link_path):
    with Vn100Emulator(link_path):
        with Vn100(link_path, baudrate=921600) as imu:
            with pytest.raises(vn.Vn100DeviceError) as e:
                imu.write_register(1, "X")  # model register is read-only
            assert e.value.code == vn.Vn100ErrorCode.UNAUTHORIZED_ACCESS
            with pytest.raises(vn.Vn100DeviceError) as e:
                imu.write_register(75, 1, 1, "01", "FFFF")  # every field at 800 Hz: too much
            assert e.value.code in (vn.Vn100ErrorCode.INVALID_PARAMETER,
                                    vn.Vn100ErrorCode.INSUFFICIENT_BAUD_RATE)
            assert imu.read_register(4) == ("2.1.0.0",)
            assert len(collect(imu, 0.1)) > 0  # still streaming


def test_unplug_replug_recovers_same_object(link_path):
    with Vn100Emulator(link_path) as emu:
        imu = Vn100(link_path, baudrate=921600, reconnect_min_s=0.01, reconnect_max_s=0.05)
        imu.open()
        try:
            assert collect(imu, 0.1)
            emu.unplug()
            t_end = time.monotonic() + 0.3
            worst = 0.0
            while time.monotonic() < t_end:
                t0 = time.monotonic()
                imu.read()
                worst = max(worst, time.monotonic() - t0)
            assert not imu.connected and worst < 0.2
            emu.replug()
            deadline = time.monotonic() + 5
            while not imu.read():
                assert time.monotonic() < deadline, "did not reconnect"
            s = imu.statistics()
            assert s.disconnects >= 1 and s.reconnects == 1
            assert collect(imu, 0.1)
        finally:
            imu.close()


def test_sensor_reset_to_factory_is_renegotiated(link_path):
    with Vn100Emulator(link_path) as emu:
        with Vn100(link_path, baudrate=921600, stale_after_s=0.1,
                   reconnect_min_s=0.01) as imu:
            assert collect(imu, 0.05)
            with emu.lock:  # power cycle without saved settings: 115200, binary off
                emu.model.flash = {k: list(v) for k, v in emu.model.flash.items()}
                emu.model.flash[5] = ["115200"]
                emu.model.reset(time.monotonic())
            # Bytes the sensor sent before its reset may still be in flight: wait for the
            # reconnect itself, then for a sample that came after it.
            deadline = time.monotonic() + 5
            got = []
            while not got:
                assert time.monotonic() < deadline, "did not renegotiate"
                samples = imu.read()
                if imu.statistics().reconnects >= 1:
                    got = [x for x in samples if x.time_startup_ns is not None]
            assert emu.model.baud == 921600


def test_corrupted_traffic_counted_and_survived(link_path):
    faults = FaultConfig(corrupt_probability=0.05, drop_probability=0.02, seed=3)
    with Vn100Emulator(link_path, faults=faults) as emu:
        imu = Vn100(link_path, baudrate=921600, command_timeout_s=0.1)
        for _ in range(5):  # a corrupted reply during configuration: just try again
            try:
                imu.open()
                break
            except vn.Vn100Error:
                continue
        try:
            samples = collect(imu, 0.5)
            s = imu.statistics()
        finally:
            imu.close()
        assert emu.fault_counts()["corrupted"] > 0 and emu.internal_errors == []
    assert len(samples) > 100 and s.crc_errors > 0 and s.missed_packets > 0


def test_emulator_cli_process(link_dir):
    link = os.path.join(link_dir, "imu")
    with emulator_process("nabi_hw.emulators.vn100", "--link", link, "--baud", "921600") as proc:
        with Vn100(link, baudrate=921600) as imu:
            assert len(collect(imu, 0.2)) > 20
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=5) == 0
    assert not os.path.lexists(link)
