"""Operational-space inversion of single support (`nabi_control.core.osc`, eqs 5.13-5.41).

Cross-checks, each of an independent computation of the same thing (STYLE.md 10):

* the Jacobians and Jdot u against finite differences of pinocchio's frame placements;
* the torques against the support-constrained forward dynamics (a KKT solve) built from
  pinocchio's crba / nonLinearEffects / rnea, with the task accelerations taken from pinocchio's
  spatial accelerations through a generic 3D body-frame formula (not the module's planar one);
* the torques against MuJoCo's own M, bias forces, site Jacobians and mj_jacDot in the 3D model,
  the stance foot constrained in 3D and the hip yaw joints held;
* the front-stance and back-stance solutions against each other through the robot's front/back
  mirror symmetry.

Seeded; every tolerance is stated where it is used.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from nabi_control.core.osc import (ACTUATED_JOINT_NAMES, N_TASK, NQ, OscError, OscResult,
                                   SingleSupportOsc)
from nabi_model.errors import ModelError
from nabi_model.model import (joint_dof_adr, joint_qpos_adr, keyframe_qpos, load_mujoco,
                              load_pinocchio)
from nabi_model.names import BASE_BODY_NAME, JOINT_NAMES, LEG_NAMES, foot_site_name

LEGS = (0, 1)
N_PIN_STATES = 50
N_MJ_STATES = 20


@pytest.fixture(scope="module")
def osc():
    return SingleSupportOsc()


@pytest.fixture(scope="module")
def mj_model():
    return load_mujoco()


@pytest.fixture(scope="module")
def q_stand(mj_model):
    return keyframe_qpos(mj_model, "stand")[7:]


def random_state(osc, rng, leg, q_stand, still_foot=True):
    """(theta, u) near a walking pose: stand joints +/- 0.3 rad, pitch +/- 0.15 rad, joint rates
    ~ 1.5 rad/s; the stance foot at the origin and still, or (still_foot False) with the base
    moved and given an arbitrary extra velocity (the algebra holds for any state)."""
    q = q_stand + rng.uniform(-0.3, 0.3, q_stand.shape)
    dq = rng.normal(0.0, 1.5, q_stand.shape)
    theta, u = osc.state_from_joints(leg, q, dq, rng.uniform(-0.15, 0.15), rng.normal(0.0, 0.5))
    if not still_foot:
        theta[:2] += rng.uniform(-1.0, 1.0, 2)
        u[:2] += rng.normal(0.0, 0.5, 2)
    return theta, u


def random_udd(rng):
    """Desired task accelerations of PD size: m/s^2, rad/s^2."""
    return rng.normal(0.0, 3.0, N_TASK)


def rot_y(phi):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def point_acc_in_B(R_WB, w_B, wdot_B, d_W, ddot_W, dddot_W):
    """d^2/dt^2 of p_B = R^T d for any 3D motion (d = point - base origin, world): with
    d/dt R^T = -[w]x R^T (w in B), p_B'' = (-[wdot]x + [w]x^2) R^T d - 2 [w]x R^T d' + R^T d''."""
    Rt = R_WB.T
    W = skew(w_B)
    return (-skew(wdot_B) + W @ W) @ Rt @ d_W - 2.0 * W @ Rt @ ddot_W + Rt @ dddot_W


def linear(motion):
    """Copy of a pinocchio Motion's linear part (``.linear`` is a view into the object, so a
    temporary must stay referenced, here by the argument, until it is copied)."""
    return np.array(motion.linear)


def angular(motion):
    return np.array(motion.angular)


def translation(placement):
    return np.array(placement.translation)


def close(actual, desired, rel):
    """|actual - desired| <= rel * max(1, |desired|_inf), elementwise."""
    desired = np.asarray(desired)
    np.testing.assert_allclose(actual, desired, rtol=0.0,
                               atol=rel * max(1.0, float(np.abs(desired).max())))


# --- 1. kinematics --------------------------------------------------------------------------
class FramePositions:
    """xi_task and xi_support (eqs 5.17-5.19) straight from pinocchio's frame placements."""

    def __init__(self, osc):
        import pinocchio as pin

        self.pin = pin
        self.model = osc.model
        self.data = osc.model.createData()
        self.base = osc.model.getFrameId(BASE_BODY_NAME)
        self.foot = [osc.model.getFrameId(foot_site_name(leg)) for leg in LEG_NAMES]

    def __call__(self, leg, theta):
        self.pin.framesForwardKinematics(self.model, self.data, theta)
        oMb = self.pin.SE3(self.data.oMf[self.base])
        p_B = translation(oMb.actInv(self.data.oMf[self.foot[1 - leg]]))
        p_s = translation(self.data.oMf[self.foot[leg]])
        return np.array([theta[1], theta[2], p_B[0], p_B[2]]), p_s[[0, 2]], oMb


@pytest.mark.parametrize("leg", LEGS)
def test_jacobians_and_jdot_match_finite_differences(osc, q_stand, leg):
    rng = np.random.default_rng(10 + leg)
    xi = FramePositions(osc)
    for _ in range(5):
        theta, u = random_state(osc, rng, leg, q_stand, still_foot=False)
        terms = osc.terms(leg, theta, u, np.zeros(N_TASK))
        xt, xs, oMb = xi(leg, theta)
        # the base frame of the model is where theta says it is (x, z, pitch about +y)
        np.testing.assert_allclose(oMb.translation, [theta[0], 0.0, theta[1]], atol=1e-12)
        np.testing.assert_allclose(oMb.rotation, rot_y(theta[2]), atol=1e-12)
        np.testing.assert_allclose(terms.result.task_position, xt, atol=1e-12)
        # central differences, h = 1e-6: truncation ~h^2, rounding ~1e-16 / h = 1e-10
        h = 1e-6
        J_t = np.empty((N_TASK, NQ))
        J_s = np.empty((2, NQ))
        for i in range(NQ):
            e = np.zeros(NQ)
            e[i] = h
            t_p, s_p, _ = xi(leg, theta + e)
            t_m, s_m, _ = xi(leg, theta - e)
            J_t[:, i] = (t_p - t_m) / (2 * h)
            J_s[:, i] = (s_p - s_m) / (2 * h)
        np.testing.assert_allclose(terms.J_t, J_t, atol=1e-8)
        np.testing.assert_allclose(terms.J_s, J_s, atol=1e-8)
        np.testing.assert_allclose(terms.result.task_velocity, J_t @ u, atol=1e-8)
        # Jdot u = d/dt (J(theta + t u) u) at t = 0 (u constant), central difference h = 1e-5
        h = 1e-5
        plus = osc.terms(leg, theta + h * u, u, np.zeros(N_TASK))
        minus = osc.terms(leg, theta - h * u, u, np.zeros(N_TASK))
        np.testing.assert_allclose(terms.Jdot_t_u, (plus.J_t @ u - minus.J_t @ u) / (2 * h),
                                   atol=1e-7)
        np.testing.assert_allclose(terms.Jdot_s_u, (plus.J_s @ u - minus.J_s @ u) / (2 * h),
                                   atol=1e-7)
        # and the cheap helpers the gait's PD uses agree with torques()
        np.testing.assert_allclose(osc.task_position(leg, theta), xt, atol=1e-12)
        np.testing.assert_allclose(osc.task_velocity(leg, theta, u),
                                   terms.result.task_velocity, atol=1e-12)


@pytest.mark.parametrize("leg", LEGS)
def test_state_from_joints_puts_the_still_stance_foot_at_the_origin(osc, q_stand, leg):
    rng = np.random.default_rng(20 + leg)
    xi = FramePositions(osc)
    q = q_stand + rng.uniform(-0.3, 0.3, q_stand.shape)
    dq = rng.normal(0.0, 1.5, q_stand.shape)
    q[[0, 3]] = [0.4, -0.3]  # hip yaw entries are ignored
    pitch, pitch_rate = 0.12, -0.7
    theta, u = osc.state_from_joints(leg, q, dq, pitch, pitch_rate)
    for k, name in enumerate(ACTUATED_JOINT_NAMES):
        assert theta[3 + k] == q[JOINT_NAMES.index(name)]
        assert u[3 + k] == dq[JOINT_NAMES.index(name)]
    assert (theta[2], u[2]) == (pitch, pitch_rate)
    _, p_s, _ = xi(leg, theta)
    np.testing.assert_allclose(p_s, 0.0, atol=1e-12)
    # the stance foot does not move along the motion: finite difference of its position
    h = 1e-6
    _, p_plus, _ = xi(leg, theta + h * u)
    _, p_minus, _ = xi(leg, theta - h * u)
    np.testing.assert_allclose((p_plus - p_minus) / (2 * h), 0.0, atol=1e-8)
    # the body is above the foot at a walking height (the stand pose is 0.75 m above the floor)
    assert 0.5 < theta[1] < 0.8


# --- 2. pinocchio: support-constrained forward dynamics -------------------------------------
def pin_constrained_forward(osc, leg, theta, u, tau_nm):
    """udot and the ground's force on the stance foot from a KKT solve built from pinocchio's
    crba, nonLinearEffects and frame Jacobian / classical acceleration (fresh Data)::

        [M  -J_s^T] [udot]   [S_a^T tau - nle]
        [J_s   0  ] [f   ] = [-Jdot_s u      ]
    """
    import pinocchio as pin

    model = osc.model
    data = model.createData()
    M = pin.crba(model, data, theta)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(model, data, theta, u)
    foot = model.getFrameId(foot_site_name(LEG_NAMES[leg]))
    pin.forwardKinematics(model, data, theta, u, np.zeros(NQ))
    pin.computeJointJacobians(model, data, theta)
    J = pin.getFrameJacobian(model, data, foot, pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
    Jdot_u = linear(pin.getFrameClassicalAcceleration(model, data, foot,
                                                      pin.LOCAL_WORLD_ALIGNED))[[0, 2]]
    K = np.zeros((NQ + 2, NQ + 2))
    K[:NQ, :NQ] = M
    K[:NQ, NQ:] = -J.T
    K[NQ:, :NQ] = J
    rhs = np.concatenate([-nle, -Jdot_u])
    rhs[3:NQ] += tau_nm
    sol = np.linalg.solve(K, rhs)
    return sol[:NQ], sol[NQ:], J, Jdot_u


def pin_task_acceleration(osc, leg, theta, u, udot):
    """(z_dd, phi_dd, swing foot acceleration in B) from pinocchio's spatial velocities and
    accelerations of base_link and the swing foot site, through `point_acc_in_B`."""
    import pinocchio as pin

    model = osc.model
    data = model.createData()
    pin.forwardKinematics(model, data, theta, u, udot)
    pin.updateFramePlacements(model, data)
    base = model.getFrameId(BASE_BODY_NAME)
    foot = model.getFrameId(foot_site_name(LEG_NAMES[1 - leg]))
    lwa, local = pin.LOCAL_WORLD_ALIGNED, pin.LOCAL
    w_B = angular(pin.getFrameVelocity(model, data, base, local))
    # for the angular part, the spatial acceleration is the derivative of w (B) as is
    wdot_B = angular(pin.getFrameAcceleration(model, data, base, local))
    a_base = linear(pin.getFrameClassicalAcceleration(model, data, base, lwa))
    a_foot = linear(pin.getFrameClassicalAcceleration(model, data, foot, lwa))
    v_base = linear(pin.getFrameVelocity(model, data, base, lwa))
    v_foot = linear(pin.getFrameVelocity(model, data, foot, lwa))
    R_WB = np.array(data.oMf[base].rotation)
    d = translation(data.oMf[foot]) - translation(data.oMf[base])
    acc_B = point_acc_in_B(R_WB, w_B, wdot_B, d, v_foot - v_base, a_foot - a_base)
    return np.array([a_base[2], wdot_B[1], acc_B[0], acc_B[2]])


@pytest.mark.parametrize("leg", LEGS)
def test_torques_give_the_desired_task_accelerations_pinocchio(osc, q_stand, leg):
    import pinocchio as pin

    rng = np.random.default_rng(30 + leg)
    worst = 0.0
    for i in range(N_PIN_STATES // 2):
        theta, u = random_state(osc, rng, leg, q_stand, still_foot=i % 2 == 0)
        udd = random_udd(rng)
        result = osc.torques(leg, theta, u, udd)
        assert isinstance(result, OscResult)
        assert result.tau_nm.shape == (4,) and result.f_support_n.shape == (2,)
        udot, f_ground, J_s, Jdot_s_u = pin_constrained_forward(osc, leg, theta, u,
                                                                result.tau_nm)
        # the KKT solution satisfies the equations of motion by an independent algorithm (rnea)
        tau_full = np.zeros(NQ)
        tau_full[3:] = result.tau_nm
        close(pin.rnea(osc.model, osc.model.createData(), theta, u, udot),
              tau_full + J_s.T @ f_ground, 1e-9)
        # tolerance 1e-8 of max(1, |.|): a few 7x7 and 9x9 solves with condition numbers
        # ~1e3-1e4 in double precision leave ~1e-12; 1e-8 still fails for any wrong term
        a_task = pin_task_acceleration(osc, leg, theta, u, udot)
        close(a_task, udd, 1e-8)
        close(J_s @ udot + Jdot_s_u, np.zeros(2), 1e-8)
        close(result.f_support_n, f_ground, 1e-8)
        worst = max(worst, float(np.abs(a_task - udd).max()))
    print(f"pinocchio cross-check, {LEG_NAMES[leg]} stance: max |task acc error| = {worst:.1e}")


@pytest.mark.parametrize("leg", LEGS)
def test_terms_satisfy_their_own_equations(osc, q_stand, leg):
    rng = np.random.default_rng(40 + leg)
    theta, u = random_state(osc, rng, leg, q_stand)
    udd = random_udd(rng)
    t = osc.terms(leg, theta, u, udd)
    # torques() (Lambda_t cancelled) and terms() (every equation as printed) agree
    fast = osc.torques(leg, theta, u, udd)
    for name in ("tau_nm", "f_support_n", "task_position", "task_velocity"):
        close(getattr(fast, name), getattr(t.result, name), 1e-10)
    S_T = np.zeros((NQ, 4))
    S_T[3:] = np.eye(4)
    Minv = np.linalg.inv(t.M)
    tau = t.result.tau_nm
    # 5.25 with udot_s = 0: mu_s + rho_s = -F_s + Jbar_s^T S_a^T tau, F_s = -f_support
    close(t.mu_s + t.rho_s, -t.F_s + t.Jbar_s_T @ S_T @ tau, 1e-10)
    np.testing.assert_array_equal(t.F_s, -t.result.f_support_n)
    # 5.34 / 5.39-5.40: Lambda_t udot_t,d + mu_t + rho_t = f_t = Jbar_t^T S_a^T tau
    close(t.Lambda_t @ udd + t.mu_t + t.rho_t, t.f_t, 1e-10)
    close(t.Jbar_t_T @ S_T @ tau, t.f_t, 1e-10)
    # the projector annihilates the support directions; the task inertia is symmetric
    close(t.J_s @ Minv @ t.N_s_T, np.zeros((2, NQ)), 1e-10)
    close(t.Lambda_t, t.Lambda_t.T, 1e-10)
    close(t.Lambda_s, t.Lambda_s.T, 1e-10)
    # 5.31: the constrained dynamics give the task accelerations
    udot = Minv @ (t.N_s_T @ (S_T @ tau - t.b - t.g) - t.gamma)
    close(t.J_t @ udot + t.Jdot_t_u, udd, 1e-8)
    # gravity is gravity: standing still, f_z carries the robot's weight up to the
    # accelerations asked for (here none)
    still = osc.terms(leg, theta, np.zeros(NQ), np.zeros(N_TASK))
    total_mass = sum(inertia.mass for inertia in osc.model.inertias)
    assert still.result.f_support_n[1] == pytest.approx(total_mass * 9.81, rel=0.3)


# --- 3. MuJoCo: the same state in the 3D model ------------------------------------------------
class MujocoSingleSupport:
    """Constrained forward dynamics of the 3D MJCF with MuJoCo's own quantities.

    Unknowns: qacc (nv), the stance foot site force (3, ground on robot, world), the two hip yaw
    torques. Equations: M qacc + qfrc_bias [- qfrc_passive] = S^T tau + J_c^T f + S_yaw^T tau_yaw,
    J_c qacc + Jdot_c qvel = 0 (site fixed in 3D, mj_jacSite / mj_jacDot), qacc_yaw = 0.
    The robot is lifted 1 m so that no contact is active (none is needed: this is algebra).
    """

    LIFT_M = 1.0

    def __init__(self, mj_model):
        import mujoco

        self.mujoco = mujoco
        self.m = mj_model
        self.d = mujoco.MjData(mj_model)
        self.qadr = joint_qpos_adr(mj_model)
        self.dadr = joint_dof_adr(mj_model)
        self.act_dof = [int(self.dadr[JOINT_NAMES.index(n)]) for n in ACTUATED_JOINT_NAMES]
        self.act_q = [int(self.qadr[JOINT_NAMES.index(n)]) for n in ACTUATED_JOINT_NAMES]
        self.yaw_dof = [int(self.dadr[JOINT_NAMES.index(n)]) for n in JOINT_NAMES
                        if n.endswith("hip_yaw")]
        self.site = [mj_model.site(foot_site_name(leg)).id for leg in LEG_NAMES]
        self.base = mj_model.body(BASE_BODY_NAME).id

    def set_state(self, theta, u):
        """Free joint at y = 0, roll = yaw = 0; qvel[0:3] world linear, qvel[3:6] body angular."""
        m, d = self.m, self.d
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[0], d.qpos[2] = theta[0], theta[1] + self.LIFT_M
        d.qpos[3:7] = [math.cos(theta[2] / 2), 0.0, math.sin(theta[2] / 2), 0.0]
        d.qpos[self.act_q] = theta[3:]
        d.qvel[0], d.qvel[2], d.qvel[4] = u[0], u[1], u[2]
        d.qvel[self.act_dof] = u[3:]
        self.mujoco.mj_forward(m, d)
        assert d.ncon == 0

    def solve(self, leg, tau_nm, with_damping=False):
        mujoco, m, d = self.mujoco, self.m, self.d
        nv = m.nv
        M = np.zeros((nv, nv))
        mujoco.mj_fullM(m, d, M)
        bias = d.qfrc_bias - (d.qfrc_passive if with_damping else 0.0)
        site = self.site[leg]
        J = np.zeros((3, nv))
        Jdot = np.zeros((3, nv))
        mujoco.mj_jacSite(m, d, J, None, site)
        mujoco.mj_jacDot(m, d, Jdot, None, d.site_xpos[site], m.site_bodyid[site])
        S_yaw = np.zeros((2, nv))
        S_yaw[[0, 1], self.yaw_dof] = 1.0
        n = nv + 3 + 2
        K = np.zeros((n, n))
        K[:nv, :nv] = M
        K[:nv, nv:nv + 3] = -J.T
        K[:nv, nv + 3:] = -S_yaw.T
        K[nv:nv + 3, :nv] = J
        K[nv + 3:, :nv] = S_yaw
        rhs = np.zeros(n)
        rhs[:nv] = -bias
        rhs[self.act_dof] += tau_nm
        rhs[nv:nv + 3] = -Jdot @ d.qvel
        sol = np.linalg.solve(K, rhs)
        return sol[:nv], sol[nv:nv + 3], sol[nv + 3:], J, Jdot

    def task_acceleration(self, leg, qacc):
        """(z_dd, phi_dd, swing foot acceleration in B) from MuJoCo's kinematics, 3D formula."""
        mujoco, m, d = self.mujoco, self.m, self.d
        swing = self.site[1 - leg]
        J = np.zeros((3, m.nv))
        Jdot = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, J, None, swing)
        mujoco.mj_jacDot(m, d, Jdot, None, d.site_xpos[swing], m.site_bodyid[swing])
        R = d.xmat[self.base].reshape(3, 3)
        w_B, wdot_B = d.qvel[3:6], qacc[3:6]
        d_W = d.site_xpos[swing] - d.xpos[self.base]
        ddot_W = J @ d.qvel - d.qvel[0:3]
        dddot_W = J @ qacc + Jdot @ d.qvel - qacc[0:3]
        acc_B = point_acc_in_B(R, w_B, wdot_B, d_W, ddot_W, dddot_W)
        return np.array([qacc[2], qacc[4], acc_B[0], acc_B[2]])


@pytest.mark.parametrize("leg", LEGS)
@pytest.mark.parametrize("damping", [False, True])
def test_torques_give_the_desired_task_accelerations_mujoco(osc, mj_model, q_stand, leg,
                                                            damping):
    """Tolerance 1e-8 of max(1, |.|): MuJoCo's M and bias agree with pinocchio's to ~1e-15
    (same file, both double precision) and mj_jacDot is analytic, so only the conditioning of
    the 17x17 and 7x7 solves (~1e-12 here) is left; no finite differences are involved."""
    rng = np.random.default_rng(50 + leg + 2 * damping)
    controller = SingleSupportOsc(osc.model, compensate_joint_damping=True) if damping else osc
    mj = MujocoSingleSupport(mj_model)
    worst = 0.0
    for _ in range(N_MJ_STATES // 2 if not damping else 3):
        theta, u = random_state(osc, rng, leg, q_stand)
        udd = random_udd(rng)
        result = controller.torques(leg, theta, u, udd)
        mj.set_state(theta, u)
        qacc, f_ground, tau_yaw, J, Jdot = mj.solve(leg, result.tau_nm, with_damping=damping)
        a_task = mj.task_acceleration(leg, qacc)
        close(a_task, udd, 1e-8)
        close(J @ qacc + Jdot @ mj.d.qvel, np.zeros(3), 1e-8)
        close(f_ground[[0, 2]], result.f_support_n, 1e-8)
        # the motion stays in the plane: nothing out of plane is needed or produced
        close(np.concatenate([qacc[[1, 3, 5]], [f_ground[1]], tau_yaw]), np.zeros(6), 1e-8)
        worst = max(worst, float(np.abs(a_task - udd).max()))
    print(f"MuJoCo cross-check, {LEG_NAMES[leg]} stance, damping {damping}: "
          f"max |task acc error| = {worst:.1e}")


# --- 4. both legs, one code path; errors -----------------------------------------------------
def mirror(theta, u):
    """Front/back mirror (x -> -x): x, phi and the joint angles change sign, front and back
    joints swap. The model is mirror symmetric (front hip at +x, back hip at -x, same links)."""
    perm = [3, 4, 5, 6]
    swap = [5, 6, 3, 4]
    out = []
    for v in (theta, u):
        w = v.copy()
        w[0], w[2] = -v[0], -v[2]
        w[perm] = -v[swap]
        out.append(w)
    return out


def test_front_and_back_stance_are_mirror_images(osc, q_stand):
    rng = np.random.default_rng(60)
    sign = np.array([1.0, -1.0, -1.0, 1.0])  # z, phi, p_x, p_z under the mirror
    for _ in range(5):
        theta, u = random_state(osc, rng, 0, q_stand, still_foot=False)
        udd = random_udd(rng)
        front = osc.torques(0, theta, u, udd)
        theta_m, u_m = mirror(theta, u)
        back = osc.torques(1, theta_m, u_m, sign * udd)
        close(back.tau_nm, -front.tau_nm[[2, 3, 0, 1]], 1e-9)
        close(back.f_support_n, front.f_support_n * [-1.0, 1.0], 1e-9)
        close(back.task_position, sign * front.task_position, 1e-12)
        close(back.task_velocity, sign * front.task_velocity, 1e-12)


def test_bad_inputs_raise_typed_errors(osc, q_stand):
    theta, u = osc.state_from_joints(0, q_stand, np.zeros(6), 0.0, 0.0)
    udd = np.zeros(N_TASK)
    for bad in (2, -1, True, 0.5, "front", None):
        with pytest.raises(ValueError, match="stance_leg"):
            osc.torques(bad, theta, u, udd)
        with pytest.raises(ValueError, match="stance_leg"):
            osc.state_from_joints(bad, q_stand, np.zeros(6), 0.0, 0.0)
    with pytest.raises(ValueError, match="theta"):
        osc.torques(0, theta[:6], u, udd)
    with pytest.raises(ValueError, match="u must"):
        osc.torques(0, theta, np.zeros(8), udd)
    with pytest.raises(ValueError, match="udot_task_desired"):
        osc.torques(0, theta, u, udd[:3])
    with pytest.raises(ValueError, match="q_joints_rad"):
        osc.state_from_joints(1, q_stand[:4], np.zeros(6), 0.0, 0.0)
    with pytest.raises(ValueError, match="dq_joints_rad_s"):
        osc.state_from_joints(1, q_stand, np.zeros((2, 3)), 0.0, 0.0)
    with pytest.raises(ValueError, match="theta"):
        osc.task_position(0, np.zeros(3))
    nan_theta = theta.copy()
    nan_theta[4] = np.nan
    with pytest.raises(OscError):
        osc.torques(0, nan_theta, u, udd)
    # the 3D free-flyer model is not the planar one
    with pytest.raises(ModelError):
        SingleSupportOsc(load_pinocchio())
    # np.integer legs are accepted and give the same answer
    np.testing.assert_array_equal(osc.torques(np.int64(1), theta, u, udd).tau_nm,
                                  osc.torques(1, theta, u, udd).tau_nm)
