"""SimulatedRobot: the simulator behind the driver interface the BEAR chain backend implements."""
import inspect

import numpy as np
import pytest

from nabi_hw.bear_backend import BearChainBackend
from nabi_model.robot_interface import MODE_DAMPING, MODE_IMPEDANCE, JointCommandArrays, RobotDriver

from nabi_sim.core.driver import SimulatedRobot
from nabi_sim.core.simulation import SimConfig, Simulation, SimulationError


def test_both_backends_offer_the_shared_interface():
    wanted = [name for name, _ in inspect.getmembers(RobotDriver, inspect.isfunction)
              if not name.startswith("_")]
    assert set(wanted) == {"start", "read", "apply", "damp", "error", "stop"}
    for backend in (SimulatedRobot, BearChainBackend):
        for name in wanted:
            assert callable(getattr(backend, name, None)), f"{backend.__name__}.{name}"


def test_apply_returns_what_the_actuators_execute():
    robot = SimulatedRobot(Simulation(SimConfig()))
    robot.start()
    command = JointCommandArrays.damping()
    command.mode[:3] = MODE_IMPEDANCE
    command.kp_nm_per_rad[:] = 20.0  # also on the damped joints: not executed there
    command.position_rad[:] = 0.3
    applied = robot.apply(command)
    assert list(applied.mode) == [MODE_IMPEDANCE] * 3 + [MODE_DAMPING] * 3
    assert applied.kp_nm_per_rad.tolist() == [20.0] * 3 + [0.0] * 3
    assert applied.position_rad[3:].tolist() == [0.0] * 3
    robot.step()
    assert robot.read().position_rad.shape == (6,) and robot.error() is None


def test_a_divergence_is_the_drivers_fault_until_reset(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the cwd
    sim = Simulation(SimConfig())
    robot = SimulatedRobot(sim)
    sim.data.qvel[:] = 1e12  # MuJoCo resets on a huge velocity and counts a warning
    with pytest.raises(SimulationError):
        robot.step()
    assert "diverged" in robot.error()
    command = JointCommandArrays.damping()
    command.mode[:] = MODE_IMPEDANCE
    assert np.all(robot.apply(command).mode == MODE_DAMPING)  # faulted: damping whatever comes
    robot.reset()
    assert robot.error() is None and np.all(robot.apply(command).mode == MODE_IMPEDANCE)
