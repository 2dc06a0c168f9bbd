"""BearBus against the BEAR emulator over real ptys: readings, writes, watchdog, e-stop,
unplug/replug, corrupted traffic, a missing actuator, the emulator CLI."""
import json
import os
import signal
import time

import pytest

from nabi_hw.core import bear_protocol as bp
from nabi_hw.drivers.bear_bus import BearBus
from nabi_hw.drivers.transport import PortUnavailableError
from nabi_hw.emulators.bear import BearEmulator
from nabi_hw.emulators.pty_server import FaultConfig

from emulator_process import emulator_process

pytestmark = pytest.mark.timeout(60)
IDS = (1, 2, 3)


def run_cycles(bus, n, goal_rad=(0.0, 0.0, 0.0), iq_a=(0.0, 0.0, 0.0)):
    return [bus.cycle(goal_rad, iq_a) for _ in range(n)]


def test_readings_flow_and_writes_reach_registers(link_path):
    with BearEmulator(link_path, IDS) as emu:
        with BearBus(link_path, IDS, reply_timeout_s=0.05, watchdog_timeout_s=0.25) as bus:
            assert all(v is not None for v in bus.ping().values())
            assert emu.config(2, "watchdog_timeout") == 250_000  # second line of defence
            bus.configure({"mode": 3, "p_gain_force": 4.0, "d_gain_force": 0.3})
            bus.enable()
            readings = run_cycles(bus, 150, (0.4, -0.3, 0.2), (0.0, 0.0, 0.0))
            assert all(r.all_fresh for r in readings[-20:])
            assert emu.status(1, "goal_position") == pytest.approx(0.4)
            assert emu.status(3, "goal_position") == pytest.approx(0.2)
            assert emu.status(2, "torque_enable") == 1
            q = readings[-1].column("present_position")
            assert q[0] > 0.0 and q[1] < 0.0  # the emulated joints move toward the goals
            s = bus.statistics()
            assert s.cycles == 150 and s.timeouts == 0 and s.checksum_errors == 0


def test_estop_reaches_actuators(link_path):
    with BearEmulator(link_path, IDS) as emu:
        with BearBus(link_path, IDS, reply_timeout_s=0.05) as bus:
            bus.enable()
            run_cycles(bus, 3)
            bus.estop()
            r = run_cycles(bus, 2)[-1]
            assert all(emu.status(i, "torque_enable") == 3 for i in IDS)
            assert all(r.error_flags(k) & bp.ErrorFlags.WATCHDOG for k in range(3))
            bus.enable()  # refused while latched
            assert set(bus.torque_state().values()) == {3}
            bus.disable()
            assert set(bus.torque_state().values()) == {0}


def test_unplug_replug_recovers_same_object(link_path):
    with BearEmulator(link_path, IDS) as emu:
        bus = BearBus(link_path, IDS, reply_timeout_s=0.05, watchdog_timeout_s=0.5,
                      reconnect_min_s=0.01, reconnect_max_s=0.05)
        bus.open()
        try:
            assert run_cycles(bus, 5)[-1].all_fresh
            emu.unplug()
            assert not os.path.lexists(link_path)
            with emu.lock:  # the actuators forget the watchdog while the port is away
                for a in emu.model.actuators.values():
                    a.config[0x1A] = 0
            # Through several reconnect back-offs (0.01-0.05 s): a cycle with the port away
            # returns at once instead of waiting out the reply timeout (0.05 s) or the back-off.
            # The median, not the worst, is judged: on a loaded machine any one cycle may lose
            # the CPU for longer than that without the driver having waited at all.
            durations_s = []
            t_end = time.monotonic() + 0.3
            while time.monotonic() < t_end or len(durations_s) < 30:
                t0 = time.monotonic()
                r = bus.cycle((0.0,) * 3, (0.0,) * 3)
                durations_s.append(time.monotonic() - t0)
                assert not any(r.fresh)
            assert not bus.connected
            assert sorted(durations_s)[len(durations_s) // 2] < 0.025  # never waits on the port
            emu.replug()
            deadline = time.monotonic() + 3.0
            while not bus.cycle((0.0,) * 3, (0.0,) * 3).all_fresh:
                assert time.monotonic() < deadline, "did not reconnect"
                time.sleep(0.005)
            s = bus.statistics()
            assert s.disconnects == 1 and s.reconnects == 1 and s.reconnect_failures >= 1
            assert emu.config(1, "watchdog_timeout") == 500_000  # re-programmed
        finally:
            bus.close()


def test_corrupted_dropped_late_traffic_is_counted_and_survived(link_path):
    faults = FaultConfig(corrupt_probability=0.04, drop_probability=0.03,
                         late_probability=0.03, late_delay_s=0.03, seed=7)
    with BearEmulator(link_path, IDS, faults=faults) as emu:
        with BearBus(link_path, IDS, reply_timeout_s=0.01, retries=1) as bus:
            readings = run_cycles(bus, 300, (0.1, 0.2, 0.3), (0.0, 0.0, 0.0))
            s = bus.statistics()
            counts = emu.fault_counts()
        assert emu.internal_errors == []
    assert counts["corrupted"] > 0 and counts["dropped"] > 0 and counts["delayed"] > 0
    assert s.cycles == 300
    assert s.checksum_errors + s.truncated + s.length_errors + s.status_byte_errors > 0
    assert s.timeouts > 0 and s.retries > 0
    assert s.complete_cycles > 250  # retries recover most cycles
    assert all(r.connected for r in readings)


def test_missing_actuator_never_hangs(link_path):
    # Actuator 4 is on the bus's list but not on the chain. What this means, without asking
    # an idle machine (the emulator is a thread of this process; beside CPU hogs one reply of
    # a present actuator may miss the reply timeout now and then):
    # - the missing actuator never hangs the bus: every cycle returns, never with it fresh, and
    #   once it has missed lost_after_cycles cycles it gets no more retries, so each cycle costs
    #   one try (counted, not timed: retries stop at lost_after_cycles x retries);
    # - the present actuators are read: cycles in which all three are fresh keep coming.
    retries, lost_after_cycles = 2, 2
    wanted_complete, max_cycles = 20, 200
    with BearEmulator(link_path, IDS):
        with BearBus(link_path, IDS + (4,), reply_timeout_s=0.05, retries=retries,
                     lost_after_cycles=lost_after_cycles) as bus:
            readings = []
            complete = 0  # cycles with a fresh reply from every present actuator
            while complete < wanted_complete:
                assert len(readings) < max_cycles, (
                    f"present actuators fresh together in only {complete} of {len(readings)} "
                    f"cycles: {[r.fresh for r in readings[-5:]]}")
                r = bus.cycle((0.0,) * 4, (0.0,) * 4)
                readings.append(r)
                complete += r.fresh[:3] == (True, True, True)
            s = bus.statistics()
    assert all(r.connected and not r.fresh[3] for r in readings)
    assert s.cycles == len(readings) and s.per_actuator_misses[4] == len(readings)
    assert s.retries == lost_after_cycles * retries


def test_open_missing_port_fails_fast(link_dir):
    bus = BearBus(os.path.join(link_dir, "nothing"), IDS)
    t0 = time.monotonic()
    with pytest.raises(PortUnavailableError, match="nothing"):
        bus.open()
    assert time.monotonic() - t0 < 1.0
    r = bus.cycle((0.0,) * 3, (0.0,) * 3)  # a bus that never opened does not try
    assert not r.connected and not any(r.fresh)


def test_emulator_cli_process(link_dir):
    link = os.path.join(link_dir, "front")
    state = os.path.join(link_dir, "front.json")
    with emulator_process("nabi_hw.emulators.bear", "--link", link, "--ids", "1", "2", "3",
                          "--state-file", state, "--state-period-s", "0.02") as proc:
        bus = BearBus(link, IDS, reply_timeout_s=0.05, reconnect_min_s=0.01,
                      reconnect_max_s=0.05)
        bus.open()
        try:
            assert run_cycles(bus, 20, (0.7, 0.0, 0.0))[-1].all_fresh
            time.sleep(0.1)
            with open(state) as f:
                snap = json.load(f)
            assert snap["actuators"]["1"]["status"]["goal_position"] == pytest.approx(0.7)
            proc.send_signal(signal.SIGUSR1)  # unplug
            deadline = time.monotonic() + 3
            while os.path.lexists(link):
                assert time.monotonic() < deadline
                time.sleep(0.01)
            run_cycles(bus, 3)
            assert not bus.connected
            proc.send_signal(signal.SIGUSR2)  # replug
            deadline = time.monotonic() + 3
            while not bus.cycle((0.0,) * 3, (0.0,) * 3).all_fresh:
                assert time.monotonic() < deadline
                time.sleep(0.005)
        finally:
            bus.close()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=5) == 0
    assert not os.path.lexists(link)
