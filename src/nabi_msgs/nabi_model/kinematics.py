"""Leg kinematics of NABi-2 in the base frame B (base_link), over pinocchio. No ROS.

Used by force control (eq 3.1, tau = J_c^T R_BN f, with J_c the 3x3 foot Jacobian of one leg),
by the double-support and pronking setpoints (eqs 3.4-3.5, 5.52-5.60, foot positions in B) and by
the estimator's leg-kinematics update (eqs 4.42-4.62).

Base-frame quantities do not depend on the floating base: the model's free-flyer root is locked at
the identity pose (`pinocchio.buildReducedModel`), so world frame = B and

    p_foot_B(q)  = position of the foot site (capsule centre) in B, m
    J_foot_B(q)  = d p_foot_B / d q_leg, 3x3, m/rad, columns hip yaw, hip pitch, knee
    v_foot_B     = J_foot_B(q) dq_leg, the foot velocity relative to the base, in B, m/s

Joint vectors are always the six angles in JOINT_NAMES order (rad); per-leg results use that
leg's three. One pinocchio Data is allocated at construction and reused; frame and joint indices
are looked up by name once. Not thread-safe (one instance per thread).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from nabi_model.errors import ModelError, NabiError
from nabi_model.names import JOINT_NAMES, LEG_NAMES, foot_site_name, leg_joint_names

if TYPE_CHECKING:  # pragma: no cover - typing only
    import pinocchio


class KinematicsError(NabiError):
    """Inverse kinematics did not converge (target out of reach or at a singularity).

    Attributes:
        leg: the leg.
        target_B: the requested foot position in B, m, shape (3,).
        residual_m: remaining position error, m.
    """

    def __init__(self, leg: str, target_B: np.ndarray, residual_m: float, iterations: int):
        super().__init__(f"{leg} leg IK did not converge to p_foot_B={np.round(target_B, 4)} "
                         f"after {iterations} iterations (residual {residual_m:.3g} m)")
        self.leg = leg
        self.target_B = np.array(target_B, dtype=float)
        self.residual_m = residual_m


def _check_leg(leg: str) -> None:
    if leg not in LEG_NAMES:
        raise ValueError(f"unknown leg {leg!r}; legs are {LEG_NAMES}")


class LegKinematics:
    """Foot positions, Jacobians and velocities in the base frame, both legs one code path.

    Args:
        pin_model: the NABi-2 pinocchio model from `nabi_model.model.load_pinocchio` (free-flyer
            root, which is locked at identity here) or an equivalent fixed-base model whose
            joints are exactly JOINT_NAMES.

    Raises:
        ModelError: the model lacks a joint or foot frame by name.
    """

    def __init__(self, pin_model: pinocchio.Model):
        import pinocchio as pin

        self._pin = pin
        model = pin_model
        if model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer":
            q_ref = pin.neutral(model)  # base at the origin, identity orientation
            model = pin.buildReducedModel(model, [1], q_ref)
        names = tuple(model.names[1:])
        if names != JOINT_NAMES:
            raise ModelError(f"pinocchio model joints {names} are not {JOINT_NAMES}")
        self.model = model
        self._data = model.createData()
        self._frame = {}
        self._v_idx = {}
        for leg in LEG_NAMES:
            site = foot_site_name(leg)
            if not model.existFrame(site):
                raise ModelError(f"pinocchio model has no frame {site!r}")
            self._frame[leg] = model.getFrameId(site)
            self._v_idx[leg] = np.array(
                [model.joints[model.getJointId(j)].idx_v for j in leg_joint_names(leg)])
        self._leg_slice = {leg: slice(3 * i, 3 * i + 3) for i, leg in enumerate(LEG_NAMES)}
        self._q = np.zeros(model.nq)

    # --- helpers -------------------------------------------------------------------------------
    def leg_slice(self, leg: str) -> slice:
        """The slice of a 6-joint vector (JOINT_NAMES order) that belongs to ``leg``."""
        _check_leg(leg)
        return self._leg_slice[leg]

    def _set_q(self, q_joints_rad) -> np.ndarray:
        q = np.asarray(q_joints_rad, dtype=float)
        if q.shape != (len(JOINT_NAMES),):
            raise ValueError(f"q_joints_rad must have shape ({len(JOINT_NAMES)},), got {q.shape}")
        self._q[:] = q
        return self._q

    def p_hip_B(self, leg: str) -> np.ndarray:
        """Hip point (intersection of the hip yaw and hip pitch axes) in B, m, shape (3,)."""
        _check_leg(leg)
        joint_id = self.model.getJointId(leg_joint_names(leg)[0])
        return self.model.jointPlacements[joint_id].translation.copy()

    def link_lengths_m(self, leg: str) -> tuple[float, float]:
        """(femur, tibia) lengths in m: hip pitch axis to knee axis, knee axis to foot centre."""
        _check_leg(leg)
        knee_id = self.model.getJointId(leg_joint_names(leg)[2])
        femur = float(np.linalg.norm(self.model.jointPlacements[knee_id].translation))
        tibia = float(np.linalg.norm(self.model.frames[self._frame[leg]].placement.translation))
        return femur, tibia

    # --- forward kinematics ----------------------------------------------------------------------
    def p_foot_B(self, q_joints_rad, leg: str | None = None) -> np.ndarray:
        """Foot centre position in B, m.

        Args:
            q_joints_rad: the six joint angles, JOINT_NAMES order, rad, shape (6,).
            leg: one leg -> shape (3,); None -> both, shape (2, 3), rows in LEG_NAMES order.
        """
        pin = self._pin
        pin.forwardKinematics(self.model, self._data, self._set_q(q_joints_rad))
        legs = LEG_NAMES if leg is None else (leg,)
        out = np.empty((len(legs), 3))
        for row, name in enumerate(legs):
            _check_leg(name)
            out[row] = pin.updateFramePlacement(self.model, self._data,
                                                self._frame[name]).translation
        return out if leg is None else out[0]

    def J_foot_B(self, q_joints_rad, leg: str) -> np.ndarray:
        """Foot Jacobian of one leg in B, shape (3, 3), m/rad.

        ``v_foot_B = J_foot_B @ dq_leg``; columns are the leg's hip yaw, hip pitch, knee. This is
        J_c of eq 3.1 (force control: ``tau_leg = J_foot_B.T @ f_B``).
        """
        _check_leg(leg)
        pin = self._pin
        J6 = pin.computeFrameJacobian(self.model, self._data, self._set_q(q_joints_rad),
                                      self._frame[leg], pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return J6[:3, self._v_idx[leg]]

    def v_foot_B(self, q_joints_rad, dq_joints_rad_s, leg: str | None = None) -> np.ndarray:
        """Foot velocity relative to the base, in B, m/s: ``J_foot_B(q, leg) @ dq_leg``.

        Args:
            q_joints_rad: six joint angles, rad, shape (6,).
            dq_joints_rad_s: six joint rates, rad/s, shape (6,).
            leg: one leg -> shape (3,); None -> both, shape (2, 3).
        """
        dq = np.asarray(dq_joints_rad_s, dtype=float)
        if dq.shape != (len(JOINT_NAMES),):
            raise ValueError(f"dq_joints_rad_s must have shape ({len(JOINT_NAMES)},), "
                             f"got {dq.shape}")
        legs = LEG_NAMES if leg is None else (leg,)
        out = np.array([self.J_foot_B(q_joints_rad, name) @ dq[self.leg_slice(name)]
                        for name in legs])
        return out if leg is None else out[0]

    # --- inverse kinematics ----------------------------------------------------------------------
    def inverse_kinematics_B(self, leg: str, p_foot_B, q_init, *, tol_m: float = 1e-10,
                             max_iterations: int = 50, damping: float = 1e-4,
                             max_step_rad: float = 0.5) -> np.ndarray:
        """Joint angles of one leg that put its foot centre at ``p_foot_B``.

        Damped least squares Newton iteration, ``dq = J^T (J J^T + damping^2 I)^-1 e``, each step
        clipped to ``max_step_rad``. The solution is the one the iteration reaches from
        ``q_init``, which selects the knee branch (e.g. knee bent outward for the stances).

        Args:
            leg: ``"front"`` or ``"back"``.
            p_foot_B: target foot centre in B, m, shape (3,).
            q_init: initial guess for the leg's three angles (hip yaw, hip pitch, knee), rad,
                shape (3,).
            tol_m: position tolerance, m.

        Returns:
            The leg's three joint angles, rad, shape (3,).

        Raises:
            KinematicsError: no convergence within ``max_iterations`` (out of reach, singular).
        """
        _check_leg(leg)
        target = np.asarray(p_foot_B, dtype=float)
        q_leg = np.array(q_init, dtype=float)
        if target.shape != (3,) or q_leg.shape != (3,):
            raise ValueError("p_foot_B and q_init must have shape (3,)")
        q_full = np.zeros(len(JOINT_NAMES))
        sl = self.leg_slice(leg)
        residual = np.inf
        for _ in range(max_iterations):
            q_full[sl] = q_leg
            err = target - self.p_foot_B(q_full, leg)
            residual = float(np.linalg.norm(err))
            if residual < tol_m:
                return q_leg
            J = self.J_foot_B(q_full, leg)
            dq = J.T @ np.linalg.solve(J @ J.T + damping ** 2 * np.eye(3), err)
            step = np.max(np.abs(dq))
            if step > max_step_rad:
                dq *= max_step_rad / step
            q_leg = q_leg + dq
        raise KinematicsError(leg, target, residual, max_iterations)
