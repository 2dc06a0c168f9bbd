"""BearChainBackend: the joint <-> register mapping as a pure function, then the backend against
the BEAR emulator on a pty (in-process thread): start in damping, limits and watchdog programmed,
arming, e-stop, faults latched and named, unplug/replug recovery, the BEAR watchdog."""
import copy
import math
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from nabi_model.robot_interface import (MODE_DAMPING, MODE_IMPEDANCE, MODE_POSITION,
                                        MODE_TORQUE, MODE_VELOCITY, JointCommandArrays)

from nabi_hw.bear_backend import (BearChainBackend, actuator_position_limits, command_to_goals)
from nabi_hw.config import parse_hardware_config
from nabi_hw.emulators.bear import BearBusModel, BearEmulator

pytestmark = pytest.mark.timeout(60)
K_T = 0.53
SHIPPED = Path(__file__).resolve().parents[1] / "config" / "hardware.yaml"


def command(mode, position=(0.0,) * 3, velocity=(0.0,) * 3, effort=(0.0,) * 3, kp=(0.0,) * 3,
            kd=(0.0,) * 3):
    return JointCommandArrays(np.array(mode, dtype=np.uint8), np.array(position, float),
                              np.array(velocity, float), np.array(effort, float),
                              np.array(kp, float), np.array(kd, float))


def test_command_to_goals_table():
    pol = np.array([1.0, 1.0, -1.0])
    off = np.array([0.0, 0.2, 0.1])
    present = np.array([0.5, 0.6, 0.7])
    cmd = command([MODE_IMPEDANCE, MODE_POSITION, MODE_TORQUE], position=(0.3, 0.1, 9.0),
                  velocity=(2.0, 0.0, 0.0), effort=(0.53, 0.0, 1.06), kp=(5.3, 0, 0),
                  kd=(0.53, 0, 0))
    goals, applied = command_to_goals(cmd, pol, off, K_T, 40.0, present, (3, 3, 3))
    assert goals.bear_mode == (3, 2, 0) and goals.torque_enable == (1, 1, 1)
    # impedance: gains / K_T in A/rad and A s/rad; goal velocity folded into the feed-forward
    assert goals.p_gain_force_a_per_rad[0] == pytest.approx(10.0)
    assert goals.d_gain_force_a_s_per_rad[0] == pytest.approx(1.0)
    assert goals.goal_iq_a[0] == pytest.approx((0.53 + 0.53 * 2.0) / K_T)
    assert goals.goal_position_rad[:2] == pytest.approx([0.3, 0.1 + 0.2])  # offset
    assert goals.goal_position_rad[2] == pytest.approx(0.7)  # torque mode: holds present
    assert goals.goal_iq_a[2] == pytest.approx(-2.0)  # polarity -1
    assert goals.p_gain_force_a_per_rad[1:] == (0.0, 0.0)
    np.testing.assert_allclose(applied.effort_nm, cmd.effort_nm)


def test_velocity_damping_and_current_clamp():
    pol = np.array([-1.0, 1.0, 1.0])
    cmd = command([MODE_VELOCITY, MODE_DAMPING, MODE_TORQUE], velocity=(1.5, 9.0, 0.0),
                  effort=(0.0, 5.0, 30.0))
    goals, applied = command_to_goals(cmd, pol, np.zeros(3), K_T, 10.0, np.array([0, 0.4, 0]),
                                      (3, 2, 3))
    assert goals.goal_velocity_rad_s == pytest.approx([-1.5, 0.0, 0.0])
    assert goals.torque_enable == (1, 3, 1)
    assert goals.bear_mode == (1, 2, 0)  # a damped joint keeps its mode: no config write
    assert goals.goal_position_rad[1] == pytest.approx(0.4) and goals.goal_iq_a[1] == 0.0
    assert goals.goal_iq_a[2] == pytest.approx(10.0)  # clamped to max_current_a
    assert applied.effort_nm[2] == pytest.approx(10.0 * K_T)  # what was really applied
    assert applied.mode[1] == MODE_DAMPING and applied.effort_nm[1] == 0.0


def test_actuator_position_limits():
    assert actuator_position_limits(1, 0.2, -1.0, 1.0) == pytest.approx((-0.8, 1.2))
    assert actuator_position_limits(-1, 0.2, -1.0, 0.5) == pytest.approx((-0.3, 1.2))
    assert actuator_position_limits(1, 0.0, -math.inf, math.inf) == pytest.approx(
        (-8 * math.pi, 8 * math.pi))


# ------------------------------------------------------------------ against the emulator

IDS = (1, 2, 3)


def chain_config(port, **bear):
    d = yaml.safe_load(SHIPPED.read_text())
    d = copy.deepcopy(d)
    d["chains"]["front"].update(port=port, ids=list(IDS), polarity=[1, 1, -1],
                                offsets_rad=[0.0, 0.2, 0.0])
    d["bear"].update(dict(reply_timeout_s=0.05, measurement_timeout_s=0.3, status_rate_hz=200.0,
                          watchdog_timeout_s=0.25), **bear)
    return parse_hardware_config(d).chains["front"]


def run(backend, cmd, n=1):
    out = None
    for _ in range(n):
        out = backend.apply(cmd)
    return out


def until(backend, cmd, cond, timeout_s=5.0, what="condition"):
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}: {backend.error()}"
        backend.apply(cmd)
        time.sleep(0.002)


def status(emu, i, name):
    return emu.status(i, name)


@pytest.fixture
def rig(link_path):
    model = BearBusModel(IDS, now_s=time.monotonic(), initial_positions_rad=[0.0, 0.7, -0.2])
    with BearEmulator(link_path, IDS, model=model) as emu:
        backend = BearChainBackend(chain_config(link_path))
        backend.start()
        try:
            yield emu, backend
        finally:
            backend.stop()


def test_starts_passive_with_limits_and_watchdog_programmed(rig):
    emu, backend = rig
    assert all(status(emu, i, "torque_enable") == 3 for i in IDS)
    assert emu.config(1, "watchdog_timeout") == 250_000
    assert emu.config(2, "limit_i_max") == pytest.approx(60.0)  # the shipped max_current_a (BEAR rating)
    assert emu.config(2, "limit_position_min") == pytest.approx(-3.05 + 0.2)
    assert emu.config(3, "limit_position_max") == pytest.approx(8 * math.pi)  # continuous knee
    m = backend.read()
    np.testing.assert_allclose(m.position_rad, [0.0, 0.5, 0.2], atol=1e-6)  # offset, polarity
    assert list(m.mode) == [MODE_DAMPING] * 3 and not backend.enabled
    # not enabled: a command is not applied
    applied = run(backend, command([MODE_TORQUE] * 3, effort=(1.0, 1.0, 1.0)), 5)
    assert list(applied.mode) == [MODE_DAMPING] * 3
    assert all(status(emu, i, "torque_enable") == 3 for i in IDS)
    assert backend.error() is None


def test_enable_applies_commands_and_estop_damps(rig):
    emu, backend = rig
    cmd = command([MODE_IMPEDANCE, MODE_POSITION, MODE_TORQUE], position=(0.3, 0.1, 0.0),
                  effort=(0.53, 0.0, 0.0106), kp=(5.3, 0, 0), kd=(0.53, 0, 0))
    ok, msg = backend.enable()
    assert ok, msg
    until(backend, cmd, lambda: all(status(emu, i, "torque_enable") == 1 for i in IDS),
          what="torque on")
    run(backend, cmd, 5)
    assert emu.config(1, "mode") == 3 and emu.config(2, "mode") == 2 and emu.config(3, "mode") == 0
    assert emu.config(1, "p_gain_force") == pytest.approx(10.0)
    assert emu.config(1, "d_gain_force") == pytest.approx(1.0)
    assert status(emu, 1, "goal_iq") == pytest.approx(1.0)
    assert status(emu, 2, "goal_position") == pytest.approx(0.3)
    assert status(emu, 3, "goal_iq") == pytest.approx(-0.02)
    until(backend, cmd, lambda: abs(backend.read().position_rad[1] - 0.1) < 0.01,
          what="position mode reaching its goal")
    backend.estop()
    run(backend, cmd, 3)
    assert all(status(emu, i, "torque_enable") == 3 for i in IDS)
    assert backend.estopped and not backend.enabled and backend.error() is None
    ok, _ = backend.enable()  # a deliberate enable clears the e-stop
    assert ok
    until(backend, cmd, lambda: all(status(emu, i, "torque_enable") == 1 for i in IDS),
          what="re-armed after e-stop")


def test_unplug_latches_a_named_fault_and_replug_recovers(rig):
    emu, backend = rig
    cmd = command([MODE_POSITION] * 3)
    assert backend.enable()[0]
    until(backend, cmd, lambda: status(emu, 1, "torque_enable") == 1, what="armed")
    emu.unplug()
    until(backend, cmd, lambda: not backend.enabled, what="fault")
    assert "disconnected" in backend.latched_fault and backend.fault_events == 1
    ok, msg = backend.enable()
    assert not ok and "disconnected" in msg
    emu.replug()
    until(backend, cmd, lambda: backend.error() is None, what="recovery")
    # never re-armed on its own; re-programmed (damping first) after the reconnection
    assert not backend.enabled and backend.latched_fault is not None
    until(backend, cmd, lambda: all(status(emu, i, "torque_enable") == 3 for i in IDS),
          what="damping after replug")
    assert emu.config(2, "limit_position_min") == pytest.approx(-3.05 + 0.2)
    assert backend.enable()[0] and backend.latched_fault is None
    until(backend, cmd, lambda: status(emu, 2, "torque_enable") == 1, what="re-armed")


def test_silent_actuator_is_a_named_fault(rig):
    emu, backend = rig
    cmd = command([MODE_POSITION] * 3)
    assert backend.enable()[0]
    until(backend, cmd, lambda: status(emu, 3, "torque_enable") == 1, what="armed")
    with emu.lock:
        del emu.model.actuators[3]  # actuator 3 stops answering (cable, power)
    until(backend, cmd, lambda: not backend.enabled, what="fault")
    assert "actuator 3 (front_knee) silent for" in backend.latched_fault
    assert all(status(emu, i, "torque_enable") == 3 for i in (1, 2))  # the rest damps
    ok, msg = backend.enable()
    assert not ok and "front_knee" in msg


def test_start_fails_naming_a_missing_actuator(link_path):
    from nabi_model.errors import NabiError

    with BearEmulator(link_path, (1, 2)):
        backend = BearChainBackend(chain_config(link_path))
        with pytest.raises(NabiError, match="3"):
            backend.start()
        backend.stop()


def test_bear_watchdog_trip_while_armed_is_a_fault(rig):
    """The second line of defence: in mode 0 the actuator damps by itself when writes stop,
    and the backend notices torque_enable = 3 it did not ask for."""
    emu, backend = rig
    cmd = command([MODE_TORQUE] * 3)
    assert backend.enable()[0]
    until(backend, cmd, lambda: all(status(emu, i, "torque_enable") == 1 for i in IDS),
          what="armed")
    run(backend, cmd, 20)
    deadline = time.monotonic() + 5
    while status(emu, 1, "torque_enable") != 3:  # the loop "hangs": no writes for > 0.25 s
        assert time.monotonic() < deadline
        time.sleep(0.02)
    until(backend, cmd, lambda: not backend.enabled, what="fault noticed")
    assert "damping (e-stop pin or BEAR watchdog)" in backend.latched_fault \
        or "watchdog" in backend.latched_fault
