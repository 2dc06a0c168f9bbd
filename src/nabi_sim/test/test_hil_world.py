"""The hardware-in-the-loop world (nabi_sim.core.hil_world) without ROS: the register law it
evaluates, both force-gain conventions, and the real drivers -- BearChainBackend and Vn100 on
the world's ptys -- reading the simulated robot and driving it; byte-level faults and what the
world measures of them. The world runs in a thread of the test process; every wait is on a
condition with a generous bound (nothing here needs an idle machine)."""
from __future__ import annotations

import copy
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from nabi_hw.bear_backend import BearChainBackend
from nabi_hw.config import parse_hardware_config
from nabi_hw.core.bear_registers import Mode, TorqueEnable
from nabi_hw.drivers.vn100 import BinaryOutputConfig, Vn100
from nabi_hw.emulators.bear import WireModel
from nabi_model.errors import ConfigError
from nabi_model.names import JOINT_NAMES
from nabi_model.robot_interface import (MODE_DAMPING, MODE_IMPEDANCE, MODE_TORQUE,
                                        JointCommandArrays)

from nabi_sim.core.actuator import TORQUE_DAMPING, TORQUE_OFF, TORQUE_ON, ActuatorConfig
from nabi_sim.core.hil_world import ChainWiring, FaultEvent, HilWorld, resolve_law
from nabi_sim.core.simulation import SimConfig, Simulation

pytestmark = pytest.mark.timeout(120)
SHIPPED = Path(__file__).resolve().parents[2] / "nabi_hw" / "config" / "hardware.yaml"
K_T = ActuatorConfig().torque_constant_nm_per_a


def hardware(tmp: Path, **bear) -> dict:
    d = copy.deepcopy(yaml.safe_load(SHIPPED.read_text()))
    for leg in d["chains"]:
        d["chains"][leg]["port"] = str(tmp / f"bear_{leg}")
    d["imu"]["port"] = str(tmp / "imu")
    # generous timeouts: the world shares the test process (and its GIL) with the backends
    d["bear"].update(dict(reply_timeout_s=0.05, measurement_timeout_s=0.5), **bear)
    return d


def wiring(hw) -> list[ChainWiring]:
    return [ChainWiring(leg, c.port, c.actuator_ids, c.joint_names,
                        tuple(j.polarity for j in c.joints), tuple(j.offset_rad for j in c.joints))
            for leg, c in hw.chains.items()]


class RunningWorld:
    def __init__(self, hw, unit="a_per_rad", faults=(), keyframe="stand"):
        self.sim = Simulation(SimConfig(control_period_s=0.0005, keyframe=keyframe))
        self.world = HilWorld(self.sim, wiring(hw), hw.imu.port, force_gain_unit=unit,
                              faults=faults)
        self._stop = threading.Event()
        self.world.open()
        self._thread = threading.Thread(target=self.world.run, args=(self._stop.is_set,),
                                        daemon=True)
        self._thread.start()

    def close(self):
        self._stop.set()
        self._thread.join(timeout=10)
        self.world.close()


@pytest.fixture
def tmp_ports(tmp_path):
    return tmp_path


def impedance(n, q, kp, kd, ff=0.0):
    return JointCommandArrays(np.full(n, MODE_IMPEDANCE, np.uint8), np.full(n, q), np.zeros(n),
                              np.full(n, ff), np.full(n, kp), np.full(n, kd))


def until(cond, backend=None, command=None, timeout_s=20.0, what="condition"):
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        if backend is not None:
            backend.apply(command)
        time.sleep(0.001)


# ----------------------------------------------------------------------------- the law

def test_resolve_law_follows_the_bear_modes_in_the_joint_frame():
    cfg = ActuatorConfig()
    on, damping, off = int(TorqueEnable.ON), int(TorqueEnable.DAMPING), int(TorqueEnable.OFF)
    # direct force, A/rad: 10 A/rad = 10 K_T N m/rad; polarity -1 and offset 0.2 rad
    law = resolve_law((on, int(Mode.FORCE), 2.0, 0.0, 0.5, 10.0, 1.0, 40.0), -1, 0.2, K_T, K_T, cfg)
    kp, kd, qg, qdg, ff, limit, te, mode = law
    assert kp == pytest.approx(10 * K_T) and kd == pytest.approx(K_T)
    assert qg == pytest.approx(-(0.5 - 0.2)) and qdg == 0.0
    assert ff == pytest.approx(-2.0 * K_T) and limit == pytest.approx(40 * K_T)
    assert (te, mode) == (TORQUE_ON, MODE_IMPEDANCE)
    # the same registers read as N m/rad: 1.89x softer for these numbers (gain per unit = 1)
    assert resolve_law((on, int(Mode.FORCE), 0.0, 0.0, 0.0, 10.0, 1.0, 40.0), 1, 0.0, 1.0, K_T,
                       cfg)[0] == pytest.approx(10.0)
    assert resolve_law((on, int(Mode.TORQUE), 3.0, 0, 0, 0, 0, 40.0), 1, 0, 1, K_T, cfg)[4:8] == \
        pytest.approx((3 * K_T, 40 * K_T, TORQUE_ON, MODE_TORQUE))
    assert resolve_law((on, int(Mode.POSITION), 0, 0, 1.0, 0, 0, 40.0), 1, 0, 1, K_T, cfg)[:3] == \
        pytest.approx((cfg.position_kp_nm_per_rad, cfg.position_kd_nm_s_per_rad, 1.0))
    assert resolve_law((damping, int(Mode.FORCE), 5, 0, 1, 9, 9, 40.0), 1, 0, 1, K_T, cfg) == \
        pytest.approx((0, cfg.damping_nm_s_per_rad, 0, 0, 0, 40 * K_T, TORQUE_DAMPING, MODE_DAMPING))
    assert resolve_law((off, int(Mode.FORCE), 5, 0, 1, 9, 9, 40.0), 1, 0, 1, K_T, cfg)[:7] == \
        pytest.approx((0, 0, 0, 0, 0, 0, TORQUE_OFF))


def test_fault_texts_parse_and_bad_ones_name_themselves():
    chains = ("front", "back")
    e = FaultEvent.parse("silent:front/2@12+1.5", chains)
    assert (e.kind, e.chain, e.actuator_id, e.start_s, e.duration_s) == ("silent", "front", 2, 12, 1.5)
    assert FaultEvent.parse(e.text(), chains) == e
    assert FaultEvent.parse("imu_crc@3", chains).duration_s == 0.0
    for bad in ("silent:front@1", "unplug:left@1+1", "melt:front@1", "imu_unplug:front@1",
                "stray:front/2@1", "corrupt:back@-1", "corrupt:back"):
        with pytest.raises(ConfigError, match="fault"):
            FaultEvent.parse(bad, chains)


# ----------------------------------------------------------------------------- drivers on it

@pytest.mark.parametrize("unit", ["a_per_rad", "nm_per_rad"])
def test_backend_drives_the_simulated_actuators_in_either_force_gain_unit(tmp_ports, unit):
    hw = parse_hardware_config(hardware(tmp_ports, force_gain_unit=unit))
    world = RunningWorld(hw, unit=unit)
    backend = BearChainBackend(hw.chains["front"])
    try:
        backend.start()
        # what the backend reads is the simulator's encoder reading of those joints
        until(lambda: backend.apply(JointCommandArrays.damping(3)) is not None and backend.all_fresh,
              what="fresh readings")
        idx = [JOINT_NAMES.index(j) for j in hw.chains["front"].joint_names]
        bank = world.sim.actuators
        assert backend.read().position_rad == pytest.approx(np.array(bank._last_list)[idx], abs=0.05)
        assert list(bank.torque_enable[idx]) == [TORQUE_DAMPING] * 3  # disarmed: damping
        ok, message = backend.enable()
        assert ok, message
        cmd = impedance(3, 0.2, kp=30.0, kd=1.5, ff=0.4)
        until(lambda: list(world.sim.actuators.torque_enable[idx]) == [TORQUE_ON] * 3
              and world.sim.actuators._kp_list[idx[0]] > 0, backend, cmd, what="torque on")
        for _ in range(5):
            backend.apply(cmd)
        laws = world.sim.actuators
        # the stiffness the world's actuators apply is the commanded one, in either convention
        # (in A/rad through the configuration's K_T, 0.53, against the actuator's 0.5333: 0.6 %
        # off, as on a robot whose torque constant is known to that precision)
        tol = 1e-4 if unit == "nm_per_rad" else 0.01
        assert [laws._kp_list[i] for i in idx] == pytest.approx([30.0] * 3, rel=tol)
        assert [laws._kd_list[i] for i in idx] == pytest.approx([1.5] * 3, rel=tol)
        assert [laws._qg_list[i] for i in idx] == pytest.approx([0.2] * 3, abs=1e-5)
        # the configuration's K_T (0.53) against the actuator's (0.5333): 0.6 % off, as on a robot
        assert [laws._ff_list[i] for i in idx] == pytest.approx([0.4] * 3, rel=0.01)
    finally:
        backend.stop()
        world.close()


def test_a_wrong_force_gain_unit_is_1_89x_stiffer(tmp_ports):
    """The configuration says A/rad, the robot reads N m/rad: the danger the first-power-on
    procedure (src/nabi_hw/README.md) exists for, reproduced at the byte level."""
    hw = parse_hardware_config(hardware(tmp_ports, force_gain_unit="a_per_rad"))
    world = RunningWorld(hw, unit="nm_per_rad")
    backend = BearChainBackend(hw.chains["back"])
    try:
        backend.start()
        assert backend.enable()[0]
        cmd = impedance(3, 0.0, kp=30.0, kd=1.0)
        idx = [JOINT_NAMES.index(j) for j in hw.chains["back"].joint_names]
        until(lambda: world.sim.actuators._kp_list[idx[0]] > 0, backend, cmd, what="gains")
        assert world.sim.actuators._kp_list[idx[0]] == pytest.approx(30.0 / 0.53, rel=1e-4)
    finally:
        backend.stop()
        world.close()


def test_replies_take_the_wire_time(tmp_ports):
    """The world sends a reply only after the exchange's bytes would have crossed the wire: at
    a slow enough modelled baud rate the driver's round trip cannot be shorter."""
    hw = parse_hardware_config(hardware(tmp_ports))
    sim = Simulation(SimConfig(control_period_s=0.0005))
    wire = WireModel(baudrate=100_000, turnaround_s=0.001)  # 100 us a byte
    world = HilWorld(sim, wiring(hw), hw.imu.port, wire=wire)
    stop = threading.Event()
    world.open()
    thread = threading.Thread(target=world.run, args=(stop.is_set,), daemon=True)
    thread.start()
    backend = BearChainBackend(hw.chains["front"])
    try:
        backend.start()
        bus = backend.bus
        request = bus._bulk.encode([0.0] * 3, [0.0] * 3, [0.0] * 3)
        floor_s = wire.transmit_s(len(request) + bus._bulk.reply_length) + wire.turnaround_s
        for _ in range(20):
            t0 = time.perf_counter()
            reading = bus.cycle([0.0] * 3, [0.0] * 3, [0.0] * 3)
            if reading.all_fresh:
                assert time.perf_counter() - t0 >= floor_s * 0.99
    finally:
        backend.stop()
        stop.set()
        thread.join(timeout=10)
        world.close()


def test_vn100_driver_decodes_the_simulated_imu(tmp_ports):
    hw = parse_hardware_config(hardware(tmp_ports))
    world = RunningWorld(hw, keyframe="rest")  # lying still: the IMU reads gravity
    imu = Vn100(hw.imu.port, baudrate=hw.imu.baudrate,
                output=BinaryOutputConfig(rate_hz=hw.imu.rate_hz))
    try:
        imu.open()
        samples = []
        until(lambda: samples.extend(imu.read()) or len(samples) > 200, what="IMU samples")
        from nabi_hw.core.vn100_protocol import to_enu_flu
        reading = to_enu_flu(samples[-1])
        truth = world.sim.ground_truth()
        # orientation of the base (the IMU's noise model: about a degree), specific force ~ g
        dot = abs(float(np.dot(reading.orientation_xyzw, truth.orientation_world_xyzw)))
        assert dot > math.cos(math.radians(5) / 2)
        assert np.linalg.norm(reading.linear_acceleration_m_per_s2) == pytest.approx(9.81, abs=2.0)
    finally:
        imu.close()
        world.close()


# ----------------------------------------------------------------------------- faults

@pytest.mark.parametrize("fault", ["unplug:front@3+0.5", "silent:front/2@3+0.5",
                                   "corrupt:front@3+0.5"])
def test_a_chain_fault_is_latched_and_measured(tmp_ports, fault):
    hw = parse_hardware_config(hardware(tmp_ports, measurement_timeout_s=0.05))
    event = FaultEvent.parse(fault, list(hw.chains))
    world = RunningWorld(hw, faults=[event])
    backend = BearChainBackend(hw.chains["front"])
    try:
        backend.start()
        assert backend.enable()[0]
        cmd = impedance(3, 0.0, kp=5.0, kd=0.5)
        rec = world.world._records[0]
        until(lambda: rec.began_s is not None, backend, cmd, what="the fault")
        assert rec.armed, "the chain was not driven yet when the fault began (3 s after start)"
        until(lambda: backend.latched_fault is not None, backend, cmd, what="the fault latched")
        until(lambda: rec.ended_s is not None, backend, cmd, what="the fault over")
        until(lambda: rec.all_damped_s is not None, backend, cmd, what="damping seen")
        # latched: the chain stays in damping after the fault is gone, until re-armed
        for _ in range(50):
            backend.apply(cmd)
        report = world.world.fault_report()[0]
        assert report["damped_after_s"] is not None and report["damped_after_s"] >= 0
        assert not report["driven_after_damping"] and report["rearmed_s"] is None
        assert not backend.enabled
        if event.kind == "corrupt":  # reachable all along: damped within a timeout and a cycle
            assert report["damped_after_s"] < 0.05 + 0.05 + 0.1
        until(lambda: not backend.faults(), backend, cmd, what="the fault cleared")
        assert backend.enable()[0]
        until(lambda: world.world.fault_report()[0]["rearmed_s"] is not None, backend, cmd,
              what="driven again after re-arming")
    finally:
        backend.stop()
        world.close()
