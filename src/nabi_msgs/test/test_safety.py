"""The safety function and the command validation, alone (STYLE.md rule 3)."""
import math
import re

import numpy as np
import pytest

from nabi_model.errors import ConfigError
from nabi_model.names import JOINT_NAMES
from nabi_model.robot_interface import (MODE_DAMPING, MODE_IMPEDANCE, MODE_TORQUE, CommandError,
                                        JointCommandArrays, command_from_fields)
from nabi_model.safety import SafetyLimits, make_safe

Q = np.zeros(6)
QD = np.zeros(6)


def impedance(effort=1.0, kp=50.0, kd=1.0):
    cmd = JointCommandArrays.damping()
    cmd.mode[:] = MODE_IMPEDANCE
    cmd.effort_nm[:] = effort
    cmd.kp_nm_per_rad[:] = kp
    cmd.kd_nm_s_per_rad[:] = kd
    return cmd


def is_damping(cmd):
    return np.all(cmd.mode == MODE_DAMPING)


def test_no_command_yet_is_passive_damping_without_a_fault():
    out = make_safe(None, math.inf, Q, QD, SafetyLimits())
    assert is_damping(out.command) and out.fault is None


@pytest.mark.parametrize("age", [0.051, math.inf, math.nan])
def test_stale_command_falls_back_to_damping(age):
    out = make_safe(impedance(), age, Q, QD, SafetyLimits(command_timeout_s=0.05))
    assert is_damping(out.command) and "stale" in out.fault


def test_fresh_valid_command_passes_unchanged():
    cmd = impedance()
    out = make_safe(cmd, 0.01, Q, QD, SafetyLimits())
    assert out.fault is None and not out.clamped
    assert np.array_equal(out.command.effort_nm, cmd.effort_nm)


def test_torque_and_gains_are_clamped():
    out = make_safe(impedance(effort=100.0, kp=1e6, kd=-3.0), 0.0, Q, QD, SafetyLimits())
    assert out.clamped and out.fault is None
    assert np.all(out.command.effort_nm == 32.0) and np.all(out.command.kp_nm_per_rad == 500.0)
    assert np.all(out.command.kd_nm_s_per_rad == 0.0)


@pytest.mark.parametrize("field", ["effort_nm", "kp_nm_per_rad", "position_rad"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_command_values_give_damping(field, bad):
    cmd = impedance()
    getattr(cmd, field)[2] = bad
    out = make_safe(cmd, 0.0, Q, QD, SafetyLimits())
    assert is_damping(out.command) and "non-finite" in out.fault


def test_position_limit_and_backend_fault_and_bad_measurement_give_damping():
    limits = SafetyLimits(position_min_rad=np.full(6, -1.0), position_max_rad=np.full(6, 1.0))
    q = Q.copy()
    q[4] = 1.2
    # outside its limit, a command that pushes the joint further out damps everything ...
    assert "limit" in make_safe(impedance(effort=100.0), 0.0, q, QD, limits).fault
    torque = impedance(kp=0.0, kd=0.0, effort=0.5)
    torque.mode[:] = MODE_TORQUE
    assert "drives [4] further out" in make_safe(torque, 0.0, q, QD, limits).fault
    # ... and one that brings it back in passes, its goals clamped into the range (a robot
    # collapsed onto a hard stop must be able to stand up)
    back = make_safe(impedance(), 0.0, q, QD, limits)  # spring to 0 from 1.2: inward
    assert back.fault is None and back.command.mode[4] == MODE_IMPEDANCE
    torque.effort_nm[:] = -0.5
    assert make_safe(torque, 0.0, q, QD, limits).fault is None
    assert "backend fault: bus" in make_safe(impedance(), 0.0, Q, QD, limits, "bus").fault
    q[4] = math.nan
    assert "measurement" in make_safe(impedance(), 0.0, q, QD, limits).fault


def test_limits_are_validated_with_the_key_named():
    with pytest.raises(ConfigError) as err:
        SafetyLimits(max_torque_nm=-1.0)
    assert err.value.key == "max_torque_nm"


def fields(**override):
    base = dict(name=list(JOINT_NAMES), mode=[MODE_TORQUE] * 6, position_rad=[0.0] * 6,
                velocity_rad_s=[0.0] * 6, effort_nm=[0.5] * 6, kp_nm_per_rad=[0.0] * 6,
                kd_nm_s_per_rad=[0.0] * 6)
    base.update(override)
    return base


def test_valid_fields_become_arrays_in_joint_order():
    f = fields(name=list(reversed(JOINT_NAMES)), effort_nm=[float(i) for i in range(6)])
    cmd = command_from_fields(**f, base=JointCommandArrays.damping())
    assert cmd.effort_nm.tolist() == [5.0, 4.0, 3.0, 2.0, 1.0, 0.0]
    assert np.all(cmd.mode == MODE_TORQUE)


def test_in_order_and_permuted_messages_give_the_same_command():
    # joints in JOINT_NAMES order take a whole-column path; any other order goes joint by joint
    rng = np.random.default_rng(4)
    cols = {k: rng.uniform(0.0, 3.0, 6).tolist() for k in
            ("position_rad", "velocity_rad_s", "effort_nm", "kp_nm_per_rad", "kd_nm_s_per_rad")}
    modes = [MODE_TORQUE, MODE_IMPEDANCE, MODE_DAMPING, MODE_IMPEDANCE, MODE_TORQUE, MODE_IMPEDANCE]
    in_order = command_from_fields(**fields(mode=modes, **cols), base=JointCommandArrays.damping())
    perm = [3, 0, 5, 1, 4, 2]
    shuffled = fields(name=[JOINT_NAMES[i] for i in perm], mode=[modes[i] for i in perm],
                      **{k: [v[i] for i in perm] for k, v in cols.items()})
    permuted = command_from_fields(**shuffled, base=JointCommandArrays.damping())
    for key in ("mode",) + tuple(cols):
        a, b = getattr(in_order, key), getattr(permuted, key)
        assert a.dtype == b.dtype and a.tolist() == b.tolist(), key


def test_a_subset_of_joints_keeps_the_rest_of_the_base():
    f = fields(name=["back_knee"], mode=[MODE_TORQUE], position_rad=[0.0], velocity_rad_s=[0.0],
               effort_nm=[2.0], kp_nm_per_rad=[0.0], kd_nm_s_per_rad=[0.0])
    cmd = command_from_fields(**f, base=JointCommandArrays.damping())
    assert cmd.mode.tolist() == [MODE_DAMPING] * 5 + [MODE_TORQUE] and cmd.effort_nm[5] == 2.0


@pytest.mark.parametrize("override, words", [
    (dict(effort_nm=[0.0] * 5), "len(name)"),
    (dict(name=["front_knee"] * 6), "twice"),
    (dict(name=["ankle"] + list(JOINT_NAMES[1:])), "unknown joint"),
    (dict(mode=[9] * 6), "unknown mode"),
    (dict(effort_nm=[math.nan] + [0.0] * 5), "nan"),
    (dict(kd_nm_s_per_rad=[-1.0] * 6), ">= 0"),
    (dict(name=[], mode=[], position_rad=[], velocity_rad_s=[], effort_nm=[], kp_nm_per_rad=[],
          kd_nm_s_per_rad=[]), "no joint"),
])
def test_bad_commands_are_rejected_and_the_base_is_untouched(override, words):
    base = JointCommandArrays.damping()
    with pytest.raises(CommandError, match=re.escape(words)):
        command_from_fields(**fields(**override), base=base)
    assert is_damping(base)
