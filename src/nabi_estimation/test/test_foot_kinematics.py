"""FootKinematics (one pinocchio pass for both feet) against LegKinematics, and the foot radius
the estimators assume against the MJCF."""
import numpy as np
import pytest

from nabi_model.names import LEG_NAMES
from nabi_estimation.core.ekf import EkfConfig
from nabi_estimation.core.foot_kinematics import FootKinematics


def test_matches_leg_kinematics(kinematics, q_stand):
    fk = FootKinematics(kinematics, rotations=True)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = q_stand + rng.uniform(-0.4, 0.4, 6)
        dq = rng.normal(size=6)
        p, J = fk.compute(q)
        np.testing.assert_allclose(p, kinematics.p_foot_B(q), atol=1e-12)
        for i, leg in enumerate(LEG_NAMES):
            np.testing.assert_allclose(J[i], kinematics.J_foot_B(q, leg), atol=1e-12)
            np.testing.assert_allclose(fk.R_B_foot[i] @ fk.R_B_foot[i].T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(fk.foot_velocity_B(dq), kinematics.v_foot_B(q, dq), atol=1e-12)


def test_foot_rotation_is_the_tibia_frame(kinematics, q_stand):
    """The rolling compensation turns the foot about the foot frame's y axis: that axis must be
    the knee axis (the capsule lies across y, parallel to it)."""
    fk = FootKinematics(kinematics, rotations=True)
    fk.compute(q_stand)
    for i in range(len(LEG_NAMES)):
        np.testing.assert_allclose(fk.R_B_foot[i][:, 1], [0.0, 1.0, 0.0], atol=1e-12)


def test_repeated_angles_reuse_the_last_pass_and_new_ones_do_not(kinematics, q_stand):
    fk = FootKinematics(kinematics)
    q = q_stand.copy()
    p0 = fk.compute(q)[0].copy()
    q[1] += 0.1                         # mutated in place: must not hit the cache
    p1 = fk.compute(q)[0].copy()
    assert not np.allclose(p0, p1)
    np.testing.assert_allclose(p1, kinematics.p_foot_B(q), atol=1e-12)
    np.testing.assert_allclose(fk.compute(q.copy())[0], p1)
    fk.rotations = True                 # switching rotations on recomputes them
    fk.compute(q)
    np.testing.assert_allclose(fk.R_B_foot[0] @ fk.R_B_foot[0].T, np.eye(3), atol=1e-12)


def test_ekf_foot_radius_is_the_model_capsule():
    import mujoco

    from nabi_model.model import load_mujoco

    m = load_mujoco()
    for leg in LEG_NAMES:
        geom = m.geom(f"{leg}_foot")
        assert geom.type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE
        assert EkfConfig().foot_radius_m == pytest.approx(float(geom.size[0]))
