"""LegKinematics: base-frame foot kinematics, cross-checked against finite differences and MuJoCo.

Every test runs for both legs through the same parametrised code (STYLE.md 8).
"""

import mujoco
import numpy as np
import pytest

from nabi_model import model as nm
from nabi_model.kinematics import KinematicsError, LegKinematics
from nabi_model.names import JOINT_NAMES, KEYFRAME_NAMES, LEG_NAMES, foot_site_name

N_RANDOM = 25


@pytest.fixture(scope="module")
def kin():
    return LegKinematics(nm.load_pinocchio())


@pytest.fixture(scope="module")
def mj_model():
    return nm.load_mujoco()


def random_joints(rng):
    return rng.uniform(-np.pi, np.pi, len(JOINT_NAMES))


@pytest.mark.parametrize("leg", LEG_NAMES)
def test_jacobian_matches_finite_differences(kin, leg):
    rng = np.random.default_rng(10)
    h = 1e-6
    for _ in range(N_RANDOM):
        q = random_joints(rng)
        J = kin.J_foot_B(q, leg)
        assert J.shape == (3, 3)
        J_fd = np.empty((3, 3))
        for col, idx in enumerate(range(*kin.leg_slice(leg).indices(len(JOINT_NAMES)))):
            dq = np.zeros(len(JOINT_NAMES))
            dq[idx] = h
            J_fd[:, col] = (kin.p_foot_B(q + dq, leg) - kin.p_foot_B(q - dq, leg)) / (2 * h)
        np.testing.assert_allclose(J, J_fd, atol=1e-6)


@pytest.mark.parametrize("leg", LEG_NAMES)
def test_feet_match_mujoco_with_base_at_identity(kin, mj_model, leg):
    rng = np.random.default_rng(11)
    data = mujoco.MjData(mj_model)
    jacp = np.zeros((3, mj_model.nv))
    site_id = mj_model.site(foot_site_name(leg)).id
    dof = nm.joint_dof_adr(mj_model)
    for _ in range(N_RANDOM):
        q, dq = random_joints(rng), rng.normal(size=len(JOINT_NAMES))
        data.qpos[:] = 0.0
        data.qpos[3] = 1.0  # base at the origin, identity orientation: world = B
        data.qpos[nm.joint_qpos_adr(mj_model)] = q
        data.qvel[:] = 0.0
        data.qvel[dof] = dq
        mujoco.mj_forward(mj_model, data)
        np.testing.assert_allclose(kin.p_foot_B(q, leg), data.site_xpos[site_id], atol=1e-9)
        mujoco.mj_jacSite(mj_model, data, jacp, None, site_id)
        np.testing.assert_allclose(kin.J_foot_B(q, leg), jacp[:, dof[kin.leg_slice(leg)]],
                                   atol=1e-9)
        np.testing.assert_allclose(kin.v_foot_B(q, dq, leg), jacp @ data.qvel, atol=1e-9)


def test_both_legs_at_once(kin):
    rng = np.random.default_rng(12)
    q, dq = random_joints(rng), rng.normal(size=len(JOINT_NAMES))
    both, v_both = kin.p_foot_B(q), kin.v_foot_B(q, dq)
    assert both.shape == v_both.shape == (len(LEG_NAMES), 3)
    for row, leg in enumerate(LEG_NAMES):
        np.testing.assert_array_equal(both[row], kin.p_foot_B(q, leg))
        np.testing.assert_allclose(v_both[row], kin.v_foot_B(q, dq, leg), atol=1e-15)


@pytest.mark.parametrize("leg", LEG_NAMES)
def test_foot_of_one_leg_ignores_the_other(kin, leg):
    rng = np.random.default_rng(13)
    q = random_joints(rng)
    other = [i for i in range(len(JOINT_NAMES))
             if i not in range(*kin.leg_slice(leg).indices(len(JOINT_NAMES)))]
    q2 = q.copy()
    q2[other] = rng.uniform(-np.pi, np.pi, len(other))
    np.testing.assert_array_equal(kin.p_foot_B(q, leg), kin.p_foot_B(q2, leg))


@pytest.mark.parametrize("leg", LEG_NAMES)
def test_ik_round_trip(kin, leg):
    rng = np.random.default_rng(14)
    sl = kin.leg_slice(leg)
    sign = 1.0 if leg == "front" else -1.0  # knee bent outward, as in the stances
    for _ in range(N_RANDOM):
        q = np.zeros(len(JOINT_NAMES))
        q[sl] = [rng.uniform(-0.5, 0.5), sign * rng.uniform(-1.8, 0.3),
                 sign * rng.uniform(0.3, 2.5)]
        target = kin.p_foot_B(q, leg)
        q_init = q[sl] + rng.normal(scale=0.1, size=3)
        q_leg = kin.inverse_kinematics_B(leg, target, q_init)
        q_sol = np.zeros(len(JOINT_NAMES))
        q_sol[sl] = q_leg
        np.testing.assert_allclose(kin.p_foot_B(q_sol, leg), target, atol=1e-9)
        np.testing.assert_allclose(q_leg, q[sl], atol=1e-6)  # same branch, same angles


@pytest.mark.parametrize("key", KEYFRAME_NAMES)
@pytest.mark.parametrize("leg", LEG_NAMES)
def test_ik_reproduces_keyframes(kin, mj_model, leg, key):
    """The keyframes are IK solutions of their foot positions (how they were computed)."""
    q_key = nm.keyframe_qpos(mj_model, key)[nm.joint_qpos_adr(mj_model)]
    sl = kin.leg_slice(leg)
    q_leg = kin.inverse_kinematics_B(leg, kin.p_foot_B(q_key, leg), q_key[sl] + 0.05)
    np.testing.assert_allclose(q_leg, q_key[sl], atol=1e-6)


@pytest.mark.parametrize("leg", LEG_NAMES)
def test_ik_out_of_reach_raises(kin, leg):
    hip = kin.p_hip_B(leg)
    with pytest.raises(KinematicsError, match=leg):
        kin.inverse_kinematics_B(leg, hip + [0.0, 0.0, -1.0], np.array([0.0, 0.1, 0.2]))


@pytest.mark.parametrize("leg", LEG_NAMES)
def test_dimensions(kin, leg):
    femur, tibia = kin.link_lengths_m(leg)
    assert femur == pytest.approx(0.35) and tibia == pytest.approx(0.35)
    q = np.zeros(len(JOINT_NAMES))  # legs straight down
    np.testing.assert_allclose(kin.p_foot_B(q, leg), kin.p_hip_B(leg) - [0, 0, femur + tibia],
                               atol=1e-12)
    assert np.sign(kin.p_hip_B(leg)[0]) == (1 if leg == "front" else -1)


def test_bad_arguments(kin):
    with pytest.raises(ValueError):
        kin.p_foot_B(np.zeros(3))
    with pytest.raises(ValueError):
        kin.J_foot_B(np.zeros(6), "middle")
    with pytest.raises(ValueError):
        kin.v_foot_B(np.zeros(6), np.zeros(5))
