"""Operational-space dynamics inversion of VCOS single support (dissertation 5.3.2.2). No ROS.

Model (eqs 5.13-5.16). The planar rigid-body model of NABi-2 in the sagittal plane, built by
`build_planar_model` from the one MJCF (`nabi_model.model.model_path`): the free-flyer root is
replaced by a composite joint PX, PZ, RY and the hip yaw joints are locked at zero
(``pinocchio.buildReducedModel``; their yokes' inertia joins the body). Generalized coordinates
and velocities, eq 5.15::

    theta = (x, z, phi, a1, a2, a3, a4)            u = d theta / dt

x, z: base_link origin in the world, m; phi: body pitch about +y (right-hand rule, positive nose
down), rad; a1..a4: front hip pitch, front knee, back hip pitch, back knee, rad. Because the
translations come first, pinocchio's velocity of this joint is exactly (xdot, zdot, phidot) in
world axes (no body-frame rotation), and pinocchio's ``integrate`` is ``theta + u dt``.

The equations of motion are eq 5.16 with the stance foot force F (the force the robot exerts on
the ground, world x and z, N)::

    M(theta) udot + b(theta, u) + g(theta) + J_s^T F = S_a^T tau

M includes the joints' armature from the MJCF; b = C(theta, u) u are the velocity products (plus
the MJCF's viscous joint damping when ``compensate_joint_damping``); S_a (4x7) selects a1..a4.
The force the ground exerts ON the robot is f_ground = -F; that is what `OscResult.f_support_n`
reports (z > 0: the ground pushes up).

Task and support coordinates (eqs 5.17-5.23), for stance leg s and swing leg w::

    theta_t = (z, phi, p_x, p_z)   p = foot site of w relative to base_link, in B (eq 5.18)
    theta_s = world (x, z) of the foot site of s (eq 5.19, r_WF = 0: the stance foot is the
              world origin in `SingleSupportOsc.state_from_joints`)
    u_t = J_t u (4x7),  u_s = J_s u (2x7);  udot_t = J_t udot + Jdot_t u,  likewise for s

J_s and Jdot_s u are pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian and classical acceleration of
the stance foot (rows x, z). For the swing foot, p = R^T (p_W - r) with R = R_y(phi) in the x-z
plane, so its rows of J_t are R^T J_W on the swing leg's joints (zero on the base) and, with
udot = 0 (so rddot = 0, phiddot = 0, and R'' = -R)::

    Jdot_p u = R^T a_W + phidot^2 p - 2 phidot K pdot,     K = R^T dR/dphi = [[0, 1], [-1, 0]]

with a_W the swing foot's classical acceleration in the world. The z and phi rows are rows of
the identity (Jdot = 0).

Inversion (eqs 5.24-5.41), Minv = M^-1::

    Lambda_s = (J_s Minv J_s^T)^-1                                  (5.26)
    Jbar_s^T = Lambda_s J_s Minv                                    (5.27)
    mu_s     = Jbar_s^T b - Lambda_s Jdot_s u                       (5.28)
    rho_s    = Jbar_s^T g                                           (5.29)
    F_s      = Jbar_s^T S_a^T tau - mu_s - rho_s      (udot_s = 0)  (5.30)
    N_s^T    = I - J_s^T Lambda_s J_s Minv = I - J_s^T Jbar_s^T     (5.33)
    gamma    = J_s^T Lambda_s Jdot_s u                              (5.32)
    constrained dynamics: M udot + N_s^T (b + g) + gamma = N_s^T S_a^T tau        (5.31)
    Lambda_t = (J_t Minv N_s^T J_t^T)^-1                            (5.35, see below)
    Jbar_t^T = Lambda_t J_t Minv N_s^T                              (5.36, see below)
    mu_t     = Jbar_t^T b - Lambda_t Jdot_t u + Lambda_t J_t Minv gamma     (5.37)
    rho_t    = Jbar_t^T g                                           (5.38)
    f_t      = Lambda_t udot_t,d + mu_t + rho_t                     (5.40)
    tau      = (Jbar_t^T S_a^T)^-1 f_t                              (5.41)
    f_support_n = -F_s

Notation and misprints (derived from 5.16, and checked against a KKT solve of the constrained
dynamics with pinocchio and against MuJoCo in ``test_osc.py``):

* Sign of the support force. Left-multiplying 5.16 by ``J_s M^-1`` gives
  ``udot_s - Jdot_s u + J_s M^-1 (b + g) = -Lambda_s^-1 F + J_s M^-1 S_a^T tau``; 5.24-5.25
  print ``+ Lambda_s^-1 f_s`` (which would make f_s = -F, the force on the robot), but 5.30
  solves 5.25 for f_s with the other sign, so 5.30 is F, the force on the ground, and 5.31-5.32
  (which substitute 5.30 into 5.16's ``+ J^T F``) are right as printed. 5.30-5.32 are used as
  printed, with 5.30 called F_s here; 5.24-5.25's f_s is -F_s.
* 5.35-5.36 print ``J_t M^-1 N_s``; left-multiplying 5.31 by ``J_t M^-1`` gives
  ``J_t M^-1 N_s^T`` (= ``J_t N_s M^-1`` with N_s = I - Minv J_s^T Lambda_s J_s), which is
  used. ``Minv N_s^T`` is symmetric, so Lambda_t is too.
* 5.33 names ``I - J_s^T Lambda_s J_s M^-1`` N_s^T, as here.

Two evaluations. `SingleSupportOsc.terms` evaluates every line above as written (diagnostics,
tests). `SingleSupportOsc.torques`, called every control tick, uses the same equations with
Lambda_t cancelled from 5.40-5.41 (Jbar_t^T S_a^T = Lambda_t A_t S_a^T, A_t = J_t M^-1 N_s^T)::

    A_t S_a^T tau = udot_t,d + A_t (b + g) - Jdot_t u + J_t M^-1 gamma

which saves a 4x4 inverse and several products; a test checks the two agree. Its cost is one
``computeAllTerms`` (M, nonlinear effects, g, joint Jacobians, and the accelerations with
udot = 0), two frame Jacobians and two classical accelerations, then one 7x7 inverse and one 4x4
solve; `benchmark` measures it (``python -m nabi_control.core.osc``). Arrays are SI: m, rad,
m/s, rad/s, N, N m.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from nabi_model.errors import ModelError, NabiError
from nabi_model.names import (BASE_BODY_NAME, JOINT_NAMES, JOINTS_PER_LEG, LEG_NAMES,
                              foot_site_name, leg_joint_names)

if TYPE_CHECKING:  # pragma: no cover - typing only
    import pinocchio

LOCKED_JOINT = "hip_yaw"
"""Locked at zero in single support (planar walking, section 5.3.2.2)."""

ACTUATED_JOINT_NAMES = tuple(f"{leg}_{joint}" for leg in LEG_NAMES for joint in JOINTS_PER_LEG
                             if joint != LOCKED_JOINT)
"""a1..a4 of eq 5.15 and the order of ``tau_nm``: front hip pitch, front knee, back hip pitch,
back knee."""

PLANAR_ROOT_NAME = "planar_root"
"""The composite PX, PZ, RY root joint of the planar model (its q and v are theta[0:3])."""

NQ = 7
N_TASK = 4


class OscError(NabiError):
    """The inversion has no solution at this state (a singular Lambda or Jbar_t^T S_a^T, e.g. a
    fully stretched leg), or produced a non-finite torque."""


def _check_leg_index(stance_leg) -> int:
    if (isinstance(stance_leg, (bool, np.bool_)) or not isinstance(stance_leg, (int, np.integer))
            or stance_leg not in (0, 1)):
        raise ValueError(f"stance_leg must be 0 ({LEG_NAMES[0]}) or 1 ({LEG_NAMES[1]}), "
                         f"got {stance_leg!r}")
    return int(stance_leg)


def _vector(x, size: int, what: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != (size,):
        raise ValueError(f"{what} must have shape ({size},), got {arr.shape}")
    return arr


def build_planar_model(path: str | os.PathLike | None = None) -> pinocchio.Model:
    """The planar pinocchio model of eqs 5.13-5.15 from the MJCF.

    ``load_pinocchio`` parses the file (free-flyer root, names checked); the free flyer and the
    hip yaw joints are locked at the neutral pose (``buildReducedModel``: base_link and the hip
    yokes become one body fixed to the universe), and that fixed-base model is appended under a
    new PX, PZ, RY composite joint (``appendModel`` moves the universe's inertia onto it). The
    joints' armature and damping are copied across by name (``appendModel`` does not keep the
    armature).

    Args:
        path: MJCF file; default `nabi_model.model.model_path()`.

    Raises:
        ModelError: the file is missing or lacks a joint or frame by name.
    """
    import pinocchio as pin

    from nabi_model.model import load_pinocchio

    ff = load_pinocchio(path)
    locked = [ff.getJointId(ff.names[1])]
    locked += [ff.getJointId(leg_joint_names(leg)[0]) for leg in LEG_NAMES]
    fixed = pin.buildReducedModel(ff, locked, pin.neutral(ff))

    root = pin.JointModelComposite(3)
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    root.addJoint(pin.JointModelRY())
    mount = pin.Model()
    joint_id = mount.addJoint(0, pin.JointModel(root), pin.SE3.Identity(), PLANAR_ROOT_NAME)
    frame_id = mount.addFrame(pin.Frame(PLANAR_ROOT_NAME + "_mount", joint_id, 0,
                                        pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    planar = pin.appendModel(mount, fixed, frame_id, pin.SE3.Identity())
    planar.gravity = ff.gravity
    armature = planar.armature.copy()
    damping = planar.damping.copy()
    for name in ACTUATED_JOINT_NAMES:
        src = fixed.joints[fixed.getJointId(name)].idx_v
        dst = planar.joints[planar.getJointId(name)].idx_v
        armature[dst] = fixed.armature[src]
        damping[dst] = fixed.damping[src]
    planar.armature = armature
    planar.damping = damping
    return planar


@dataclass(frozen=True)
class OscResult:
    """Output of `SingleSupportOsc.torques`.

    tau_nm: (4,) joint torques, N m, [front hip pitch, front knee, back hip pitch, back knee]
        (eq 5.41). The hip yaw joints get nothing here; hold them at zero separately.
    f_support_n: (2,) world (x, z) force the ground exerts on the robot at the stance foot, N
        (minus F_s of eq 5.30, see the module docstring; z > 0 is the ground pushing up). The
        inversion does not check friction or unilaterality: f_z < 0 or |f_x| > mu f_z means the
        foot would lift or slip.
    task_position: (4,) theta_t of eq 5.18: body height z (m), pitch phi (rad), swing foot
        (p_x, p_z) relative to base_link in B (m).
    task_velocity: (4,) u_t = J_t u: (m/s, rad/s, m/s, m/s).
    """
    tau_nm: np.ndarray
    f_support_n: np.ndarray
    task_position: np.ndarray
    task_velocity: np.ndarray


@dataclass(frozen=True)
class OscTerms:
    """Every quantity of eqs 5.16-5.41 at one state (copies), for tests and diagnostics.

    Shapes: M (7,7), b (7,) (velocity products, plus damping if compensated), g (7,), J_t (4,7),
    Jdot_t_u (4,), J_s (2,7), Jdot_s_u (2,), Lambda_s (2,2), Jbar_s_T (2,7), mu_s (2,),
    rho_s (2,), F_s (2,) (eq 5.30: the force the robot exerts on the ground, N), N_s_T (7,7),
    gamma (7,), Lambda_t (4,4), Jbar_t_T (4,7), mu_t (4,), rho_t (4,), f_t (4,), and the
    `OscResult` in ``result``.
    """
    M: np.ndarray
    b: np.ndarray
    g: np.ndarray
    J_t: np.ndarray
    Jdot_t_u: np.ndarray
    J_s: np.ndarray
    Jdot_s_u: np.ndarray
    Lambda_s: np.ndarray
    Jbar_s_T: np.ndarray
    mu_s: np.ndarray
    rho_s: np.ndarray
    F_s: np.ndarray
    N_s_T: np.ndarray
    gamma: np.ndarray
    Lambda_t: np.ndarray
    Jbar_t_T: np.ndarray
    mu_t: np.ndarray
    rho_t: np.ndarray
    f_t: np.ndarray
    result: OscResult


class SingleSupportOsc:
    """Task-space inverse dynamics of single support, both legs one code path (STYLE.md 8).

    Args:
        pin_model_planar: the planar model of `build_planar_model` (default: built from the
            MJCF). Its q must be theta of eq 5.15: the PX, PZ, RY root first, then
            ACTUATED_JOINT_NAMES in that order.
        compensate_joint_damping: add the MJCF's viscous joint damping (``model.damping``,
            N m s/rad) to b, so that the torques also cancel it. Off by default: the
            dissertation's b holds the velocity products only.

    One pinocchio Data per instance, reused: not thread-safe (one instance per thread).

    Raises:
        ModelError: the model's coordinates are not theta, or a foot or base frame is missing.
    """

    def __init__(self, pin_model_planar: pinocchio.Model | None = None, *,
                 compensate_joint_damping: bool = False):
        import pinocchio as pin

        self._pin = pin
        model = build_planar_model() if pin_model_planar is None else pin_model_planar
        if model.nq != NQ or model.nv != NQ:
            raise ModelError(f"planar model must have nq = nv = {NQ}, got {model.nq}, {model.nv}")
        if not model.existJointName(PLANAR_ROOT_NAME) or model.getJointId(PLANAR_ROOT_NAME) != 1:
            raise ModelError(f"planar model's first joint must be {PLANAR_ROOT_NAME!r}")
        idx = []
        for name in ACTUATED_JOINT_NAMES:
            if not model.existJointName(name):
                raise ModelError(f"planar model has no joint {name!r}")
            idx.append(model.joints[model.getJointId(name)].idx_q)
        if idx != list(range(3, NQ)):
            raise ModelError(f"planar model's joints {ACTUATED_JOINT_NAMES} must be theta[3:7], "
                             f"found at {idx}")
        frames = [foot_site_name(leg) for leg in LEG_NAMES] + [BASE_BODY_NAME]
        missing = [f for f in frames if not model.existFrame(f)]
        if missing:
            raise ModelError(f"planar model has no frame(s) {missing}")

        self.model = model
        self._data = model.createData()
        self._data_state = model.createData()
        self._foot = tuple(model.getFrameId(foot_site_name(leg)) for leg in LEG_NAMES)
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._damping = np.array(model.damping, dtype=float) if compensate_joint_damping else None
        # theta index of each actuated joint in a 6-vector in JOINT_NAMES order
        self._joint_index = np.array([JOINT_NAMES.index(n) for n in ACTUATED_JOINT_NAMES])
        # each leg's columns of theta (hip pitch, knee), LEG_NAMES order
        self._leg_cols = tuple(slice(3 + 2 * i, 5 + 2 * i) for i in range(len(LEG_NAMES)))
        self._J_t = np.zeros((N_TASK, NQ))
        self._J_t[0, 1] = 1.0  # z
        self._J_t[1, 2] = 1.0  # phi
        self._eye = np.eye(NQ)

    # --- state -----------------------------------------------------------------------------
    def state_from_joints(self, stance_leg: int, q_joints_rad, dq_joints_rad_s, pitch_rad: float,
                          pitch_rate_rad_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Proprioceptive (theta, u) with the stance foot site as the world origin.

        The base position puts the stance foot at x = z = 0 (eq 5.19 with r_WF = 0), and the
        base velocity is the one for which the stance foot is still (J_s u = 0): no odometry.

        Args:
            stance_leg: 0 (front) or 1 (back).
            q_joints_rad: (6,) joint angles in JOINT_NAMES order, rad; hip yaw entries ignored.
            dq_joints_rad_s: (6,) joint rates, same order, rad/s.
            pitch_rad: body pitch about +y (positive nose down), rad.
            pitch_rate_rad_s: its rate (the body's angular velocity about y), rad/s.

        Returns:
            theta (7,) and u (7,) of eq 5.15 (new arrays).

        Raises:
            ValueError: bad stance_leg or input shapes.
        """
        leg = _check_leg_index(stance_leg)
        q = _vector(q_joints_rad, len(JOINT_NAMES), "q_joints_rad")
        dq = _vector(dq_joints_rad_s, len(JOINT_NAMES), "dq_joints_rad_s")
        theta = np.zeros(NQ)
        u = np.zeros(NQ)
        theta[2] = pitch_rad
        theta[3:] = q[self._joint_index]
        u[2] = pitch_rate_rad_s
        u[3:] = dq[self._joint_index]
        pin, model, data = self._pin, self.model, self._data_state
        foot = self._foot[leg]
        pin.computeJointJacobians(model, data, theta)
        oMf = pin.updateFramePlacement(model, data, foot)  # keep: translation is a view into it
        J = pin.getFrameJacobian(model, data, foot, self._lwa)
        theta[0] = -oMf.translation[0]
        theta[1] = -oMf.translation[2]
        # J_s u = 0 with J_s[:, 0:2] = I (translation of the base moves the foot one-to-one)
        u[0] = -J[0, 2:] @ u[2:]
        u[1] = -J[2, 2:] @ u[2:]
        return theta, u

    # --- task kinematics ---------------------------------------------------------------------
    def task_position(self, stance_leg: int, theta) -> np.ndarray:
        """theta_t (4,) of eq 5.18: (z m, phi rad, swing foot p_x m, p_z m in B). New array."""
        leg = _check_leg_index(stance_leg)
        theta = _vector(theta, NQ, "theta")
        pin = self._pin
        pin.forwardKinematics(self.model, self._data_state, theta)
        oMf = pin.updateFramePlacement(self.model, self._data_state, self._foot[1 - leg])
        p_W = oMf.translation
        out = np.empty(N_TASK)
        out[0] = theta[1]
        out[1] = theta[2]
        out[2:] = self._to_B(theta[2], p_W[0] - theta[0], p_W[2] - theta[1])
        return out

    def task_velocity(self, stance_leg: int, theta, u) -> np.ndarray:
        """u_t = J_t u (4,) of eq 5.22: (zdot m/s, phidot rad/s, swing foot in B m/s). New array."""
        leg = _check_leg_index(stance_leg)
        theta = _vector(theta, NQ, "theta")
        u = _vector(u, NQ, "u")
        pin, model, data = self._pin, self.model, self._data_state
        swing = self._foot[1 - leg]
        pin.computeJointJacobians(model, data, theta)
        J = pin.getFrameJacobian(model, data, swing, self._lwa)
        cols = self._leg_cols[1 - leg]
        v_W = J[0:3:2, cols] @ u[cols]
        out = np.empty(N_TASK)
        out[0] = u[1]
        out[1] = u[2]
        out[2:] = self._to_B(theta[2], v_W[0], v_W[1])
        return out

    @staticmethod
    def _to_B(phi: float, x_W: float, z_W: float) -> tuple[float, float]:
        """R^T (x, z), R = R_y(phi) in the x-z plane: x_W = c x_B + s z_B, z_W = -s x_B + c z_B."""
        c, s = math.cos(phi), math.sin(phi)
        return c * x_W - s * z_W, s * x_W + c * z_W

    # --- inversion ---------------------------------------------------------------------------
    def torques(self, stance_leg: int, theta, u, udot_task_desired) -> OscResult:
        """Joint torques that give the desired task accelerations in single support (eq 5.41).

        Evaluates 5.40-5.41 with Lambda_t cancelled (the module docstring's "fast path"); the
        same torques as `terms`, which evaluates every equation as printed.

        Args:
            stance_leg: 0 (front) or 1 (back); the other leg swings.
            theta: (7,) generalized coordinates of eq 5.15 (e.g. from `state_from_joints`).
            u: (7,) generalized velocities.
            udot_task_desired: (4,) udot_t,d of eq 5.42: (z_dd m/s^2, phi_dd rad/s^2,
                swing p_x_dd, p_z_dd m/s^2 in B).

        Raises:
            ValueError: bad stance_leg or input shapes.
            OscError: the inversion is singular here or gives a non-finite torque.
        """
        leg = _check_leg_index(stance_leg)
        theta = _vector(theta, NQ, "theta")
        u = _vector(u, NQ, "u")
        udd = _vector(udot_task_desired, N_TASK, "udot_task_desired")
        M, nle, J_t, Jdot_t_u, J_s, Jdot_s_u, x_t, u_t = self._kinematics(leg, theta, u)
        try:
            Minv = np.linalg.inv(M)
            A_s = J_s @ Minv                                   # J_s M^-1
            Lambda_s = _inv2(A_s @ J_s.T)                      # 5.26
            Jbar_s_T = Lambda_s @ A_s                          # 5.27
            LJdot_s_u = Lambda_s @ Jdot_s_u
            P = Minv - A_s.T @ Jbar_s_T                        # M^-1 N_s^T (5.33)
            A_t = J_t @ P                                      # Lambda_t^-1 Jbar_t^T (5.36)
            # Lambda_t^-1 (f_t) = udot_t,d + Lambda_t^-1 (mu_t + rho_t)   (5.37-5.38, 5.40)
            #   = udot_t,d + A_t (b + g) - Jdot_t u + J_t M^-1 gamma,  M^-1 gamma = A_s^T LJdot_s_u
            rhs = udd + A_t @ nle - Jdot_t_u + J_t @ (A_s.T @ LJdot_s_u)
            tau = np.linalg.solve(A_t[:, 3:], rhs)             # 5.41, S_a^T picks theta[3:7]
        except np.linalg.LinAlgError as err:
            raise OscError(f"single-support inversion is singular at theta={np.round(theta, 4)}: "
                           f"{err}") from err
        # 5.30 with mu_s + rho_s = Jbar_s^T (b + g) - Lambda_s Jdot_s u: F_s, the force the
        # robot exerts on the ground (F of 5.16); the ground's force on the robot is -F_s
        f_ground = Jbar_s_T @ nle - Jbar_s_T[:, 3:] @ tau
        f_ground -= LJdot_s_u
        self._check_finite(theta, tau, f_ground)
        return OscResult(tau_nm=tau, f_support_n=f_ground, task_position=x_t, task_velocity=u_t)

    def terms(self, stance_leg: int, theta, u, udot_task_desired) -> OscTerms:
        """Every quantity of eqs 5.16-5.41, each evaluated as written in the module docstring
        (slower than `torques`; for tests and diagnostics). Same arguments and errors."""
        leg = _check_leg_index(stance_leg)
        theta = _vector(theta, NQ, "theta")
        u = _vector(u, NQ, "u")
        udd = _vector(udot_task_desired, N_TASK, "udot_task_desired")
        M, nle, J_t, Jdot_t_u, J_s, Jdot_s_u, x_t, u_t = self._kinematics(leg, theta, u)
        M = M.copy()
        g = self._data.g.copy()
        b = nle - g
        S_a_T = self._eye[:, 3:]
        try:
            Minv = np.linalg.inv(M)
            Lambda_s = np.linalg.inv(J_s @ Minv @ J_s.T)                        # 5.26
            Jbar_s_T = Lambda_s @ J_s @ Minv                                    # 5.27
            mu_s = Jbar_s_T @ b - Lambda_s @ Jdot_s_u                           # 5.28
            rho_s = Jbar_s_T @ g                                                # 5.29
            N_s_T = self._eye - J_s.T @ Lambda_s @ J_s @ Minv                   # 5.33
            gamma = J_s.T @ Lambda_s @ Jdot_s_u                                 # 5.32
            Lambda_t = np.linalg.inv(J_t @ Minv @ N_s_T @ J_t.T)                # 5.35
            Jbar_t_T = Lambda_t @ J_t @ Minv @ N_s_T                            # 5.36
            mu_t = (Jbar_t_T @ b - Lambda_t @ Jdot_t_u
                    + Lambda_t @ J_t @ Minv @ gamma)                            # 5.37
            rho_t = Jbar_t_T @ g                                                # 5.38
            f_t = Lambda_t @ udd + mu_t + rho_t                                 # 5.40
            tau = np.linalg.solve(Jbar_t_T @ S_a_T, f_t)                        # 5.41
        except np.linalg.LinAlgError as err:
            raise OscError(f"single-support inversion is singular at theta={np.round(theta, 4)}: "
                           f"{err}") from err
        F_s = Jbar_s_T @ S_a_T @ tau - mu_s - rho_s                             # 5.30
        self._check_finite(theta, tau, F_s)
        result = OscResult(tau_nm=tau, f_support_n=-F_s, task_position=x_t, task_velocity=u_t)
        return OscTerms(M=M, b=b, g=g, J_t=J_t, Jdot_t_u=Jdot_t_u, J_s=J_s, Jdot_s_u=Jdot_s_u,
                        Lambda_s=Lambda_s, Jbar_s_T=Jbar_s_T, mu_s=mu_s, rho_s=rho_s, F_s=F_s,
                        N_s_T=N_s_T, gamma=gamma, Lambda_t=Lambda_t, Jbar_t_T=Jbar_t_T,
                        mu_t=mu_t, rho_t=rho_t, f_t=f_t, result=result)

    @staticmethod
    def _check_finite(theta, tau, force):
        if not (np.isfinite(tau).all() and np.isfinite(force).all()):
            raise OscError(f"single-support inversion gave a non-finite torque or force at "
                           f"theta={np.round(theta, 4)}")

    def _kinematics(self, leg: int, theta: np.ndarray, u: np.ndarray):
        """M, b + g, J_t, Jdot_t u, J_s, Jdot_s u, theta_t, u_t at (theta, u) (eqs 5.16-5.23).

        M is a view into pinocchio's Data (valid until the next call); the rest are new arrays.
        """
        pin, model, data, lwa = self._pin, self.model, self._data, self._lwa
        stance, swing = self._foot[leg], self._foot[1 - leg]

        # M, b + g (nle), g, joint Jacobians, and the body accelerations with udot = 0
        pin.computeAllTerms(model, data, theta, u)
        nle = data.nle + self._damping * u if self._damping is not None else data.nle.copy()

        # support: eqs 5.19, 5.21, 5.23 (rows x, z = 0 and 2 of the linear part)
        # (pinocchio's Motion / SE3 .linear / .translation are views into the object: keep the
        # object alive until the copy)
        J_s = pin.getFrameJacobian(model, data, stance, lwa)[0:3:2]
        acc = pin.getFrameClassicalAcceleration(model, data, stance, lwa)
        Jdot_s_u = acc.linear[0:3:2].copy()

        # task: eqs 5.17-5.18, 5.20, 5.22 (see the module docstring for the swing foot rows)
        phi, phidot = theta[2], u[2]
        c, s = math.cos(phi), math.sin(phi)
        Rt = np.array(((c, -s), (s, c)))  # R^T in the x-z plane
        cols = self._leg_cols[1 - leg]
        J_t = self._J_t.copy()
        J_t[2:, cols] = Rt @ pin.getFrameJacobian(model, data, swing, lwa)[0:3:2, cols]
        oMf = pin.updateFramePlacement(model, data, swing)
        p_B = Rt @ (oMf.translation[0:3:2] - theta[:2])
        v_B = J_t[2:, cols] @ u[cols]
        acc = pin.getFrameClassicalAcceleration(model, data, swing, lwa)
        Jdot_t_u = np.zeros(N_TASK)
        Jdot_t_u[2:] = Rt @ acc.linear[0:3:2] + (phidot * phidot) * p_B
        Jdot_t_u[2] -= 2.0 * phidot * v_B[1]
        Jdot_t_u[3] += 2.0 * phidot * v_B[0]

        x_t = np.array((theta[1], phi, p_B[0], p_B[1]))
        u_t = np.array((u[1], phidot, v_B[0], v_B[1]))
        return data.M, nle, J_t, Jdot_t_u, J_s, Jdot_s_u, x_t, u_t


def _inv2(a: np.ndarray) -> np.ndarray:
    """Inverse of a 2x2 matrix (closed form; np.linalg.inv costs several times more here)."""
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    if det == 0.0 or not math.isfinite(det):
        raise np.linalg.LinAlgError("singular 2x2 matrix")
    return np.array(((a[1, 1], -a[0, 1]), (-a[1, 0], a[0, 0]))) / det


def benchmark(n_calls: int = 2000, seed: int = 0) -> dict[str, float]:
    """Median and 90th-percentile wall time of `SingleSupportOsc.torques` (and of the state and
    task helpers) over ``n_calls`` calls at seeded states near the stand pose, in microseconds."""
    from nabi_model.model import keyframe_qpos, load_mujoco

    osc = SingleSupportOsc()
    rng = np.random.default_rng(seed)
    q0 = keyframe_qpos(load_mujoco(), "stand")[7:]
    states = []
    for i in range(64):
        q = q0 + rng.uniform(-0.2, 0.2, q0.shape)
        dq = rng.normal(0.0, 1.0, q0.shape)
        states.append((i % 2, *osc.state_from_joints(i % 2, q, dq, rng.uniform(-0.1, 0.1),
                                                     rng.normal(0.0, 0.5)),
                       rng.normal(0.0, 1.0, N_TASK), q, dq))
    out = {}
    for name, call in (
            ("torques_us", lambda st: osc.torques(st[0], st[1], st[2], st[3])),
            ("state_from_joints_us", lambda st: osc.state_from_joints(st[0], st[4], st[5], 0.0,
                                                                      0.0)),
            ("task_position_us", lambda st: osc.task_position(st[0], st[1])),
            ("task_velocity_us", lambda st: osc.task_velocity(st[0], st[1], st[2]))):
        times = np.empty(n_calls)
        for i in range(n_calls):
            st = states[i % len(states)]
            t0 = time.perf_counter()
            call(st)
            times[i] = time.perf_counter() - t0
        out[name] = float(np.median(times) * 1e6)
        out[name.replace("_us", "_p90_us")] = float(np.percentile(times, 90) * 1e6)
    return out


if __name__ == "__main__":  # pragma: no cover - manual benchmark
    for key, value in benchmark().items():
        print(f"{key:28s} {value:8.1f}")
