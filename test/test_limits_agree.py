"""One set of command limits (issue 19 item 8, issue 13): the simulator clamps and damps on
exactly what the robot's hardware managers do, and the gait controller never asks for more
torque than the hardware passes -- a command clamped joint by joint downstream would turn the
foot force the controller computed (with the shipped 40 A / 20 N m the hardware-in-the-loop robot
hopped 0.16 m instead of 0.20 m and directional pronking did not move)."""
import dataclasses

import numpy as np
import pytest
from nabi_testing import require

require("rclpy")  # sim_node imports it

from nabi_control.core.config import GaitControllerConfig
from nabi_hw.bear_backend import robot_safety_limits, safety_limits
from nabi_hw.config import load_hardware_config
from nabi_model.names import JOINT_NAMES
from nabi_sim.sim_node import robot_limits


def test_the_simulator_applies_the_hardware_managers_limits():
    hardware = load_hardware_config()
    sim = robot_limits("")
    robot = robot_safety_limits(hardware)
    for f in dataclasses.fields(robot):
        assert np.array_equal(np.asarray(getattr(sim, f.name)), np.asarray(getattr(robot, f.name))), f.name
    # and those are each chain's own, joint for joint
    for chain in hardware.chains.values():
        limits = safety_limits(chain)
        idx = [JOINT_NAMES.index(j.name) for j in chain.joints]
        assert np.array_equal(sim.position_min_rad[idx], limits.position_min_rad)
        assert np.array_equal(sim.position_max_rad[idx], limits.position_max_rad)
        assert sim.max_torque_nm == limits.max_torque_nm
    assert sim.has_position_limits and np.isfinite(sim.position_max_rad[0])


def test_the_controller_asks_for_no_more_torque_than_the_hardware_passes():
    robot = GaitControllerConfig().robot
    most_nm = robot.peak_torque_nm * robot.torque_margin
    for chain in load_hardware_config().chains.values():
        assert most_nm <= chain.max_torque_nm, chain.name
        assert most_nm <= chain.max_current_a * chain.torque_constant_nm_per_a, chain.name


def test_a_bad_hardware_config_for_the_simulator_is_named(tmp_path):
    from nabi_model.errors import NabiError
    with pytest.raises(NabiError, match="hardware_config"):
        robot_limits(str(tmp_path / "nope.yaml"))


def test_the_urdfs_velocity_limit_is_the_hardwares():
    """The URDF (robot_description) takes its joint velocity limit from the MJCF's custom
    numeric; the robot's actuators are held to hardware.yaml's max_velocity_rad_s."""
    import xml.etree.ElementTree as ET

    from nabi_model.urdf import urdf_path
    limits = {float(limit.get("velocity"))
              for limit in ET.parse(urdf_path()).getroot().iter("limit")}
    chains = load_hardware_config().chains.values()
    assert limits == {chain.max_velocity_rad_s for chain in chains}
