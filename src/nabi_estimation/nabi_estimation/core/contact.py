"""Foot contact detection from proprioception, with hysteresis. No ROS.

NABi-2 has no foot or torque sensors: the BEAR actuators report current (torque = K_T i) and
the joint encoders angle and rate (dissertation 3.2, 4.4.2, 4.6). Per leg this module combines

* the ground reaction force estimated from the actuator torques through the massless-leg model
  of eq 3.1 (tau = J^T R_BN f): the force the ground exerts on the foot, in B, is
  ``f_B = -(J^T)^-1 tau`` (solved as damped least squares so that a stretched leg does not blow
  up), and its world-vertical part ``f_n = e_z . R_WB f_B`` is the normal force;
* when the base velocity is known (from the EKF), the foot's world velocity
  ``v_foot_W = v_B + R_WB (w x s + J dq)``, which is zero for a foot that stands still. It
  overrules a force that says the foot stands for at most ``max_speed_veto_s`` in a row: long
  enough to keep a flying leg's torques (20-30 N for a few milliseconds) from reading as a
  touchdown, not so long that a base velocity which has run off keeps loaded feet "in the air"
  -- the estimate then gets no kinematic update to correct that velocity, and on a tilting
  ground odom ran off at 1.3 m/s for good;
* when the gait controller gives the foot's reference position, the deviation of the measured
  foot from it (touchdown by trajectory deviation, as the VCOS walking of chapter 5 uses).

Touchdown evidence: ``f_n > force_on_n`` with the foot not moving faster than
``max_stance_foot_speed_m_s`` (when known), or a deviation above ``deviation_on_m``.
Liftoff evidence: ``f_n < force_off_n`` (and no deviation), or the foot moving faster than the
stance limit. Hysteresis: the two force thresholds, a debounce (the evidence has to hold that
long) and a minimum dwell in each state. The gait controller's own contact state can be given
instead (``external_contact``); it then wins, and the detector follows it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nabi_model.errors import ConfigError
from nabi_model.names import LEG_NAMES
from nabi_model.robot_interface import JointMeasurements

from nabi_estimation.core.foot_kinematics import FootKinematics

N_LEGS = len(LEG_NAMES)


@dataclass(frozen=True)
class ContactDetectorConfig:
    """Thresholds of `ContactDetector`. SI units.

    force_on_n / force_off_n: normal force above which touchdown, below which liftoff is
        evidenced (on > off: the hysteresis band). The robot weighs 108 N, 54 N per standing
        foot; a swinging leg's inertia shows as up to a few tens of N under the massless-leg
        model, so a gait that swings hard should raise the thresholds or give its own contacts.
    touchdown_debounce_s / liftoff_debounce_s: how long the evidence must hold.
    min_stance_s / min_swing_s: minimum time in contact / in the air before switching back.
    max_stance_foot_speed_m_s: a foot moving faster than this in the world is not standing
        (used only when the base velocity is given).
    deviation_on_m: foot deviation from its reference that evidences touchdown (only when a
        reference is given).
    jacobian_damping_m: damping of the least-squares force solve, m.
    max_speed_veto_s: the foot-speed test overrules the force evidence for at most this long
        in a row (module docstring), s.
    """
    force_on_n: float = 30.0
    force_off_n: float = 15.0
    touchdown_debounce_s: float = 0.002
    liftoff_debounce_s: float = 0.004
    min_stance_s: float = 0.02
    min_swing_s: float = 0.02
    max_stance_foot_speed_m_s: float = 0.5
    deviation_on_m: float = 0.03
    jacobian_damping_m: float = 1e-3
    max_speed_veto_s: float = 0.1

    def __post_init__(self):
        for key, value in self.__dict__.items():
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value >= 0):
                raise ConfigError(key, f"must be finite and >= 0, got {value!r}")
        if not self.force_on_n > self.force_off_n:
            raise ConfigError("force_on_n", f"must exceed force_off_n ({self.force_off_n} N) "
                                            f"for hysteresis, got {self.force_on_n}")
        for key in ("max_stance_foot_speed_m_s", "deviation_on_m", "jacobian_damping_m",
                    "max_speed_veto_s"):
            if getattr(self, key) <= 0:
                raise ConfigError(key, "must be > 0")


@dataclass
class ContactEstimate:
    """One detector output; per-leg arrays in LEG_NAMES order.

    in_contact (N_LEGS,) bool; normal_force_n (N_LEGS,): estimated world-vertical ground
    reaction, N; foot_force_B_n (N_LEGS, 3): estimated ground reaction on the foot in B, N;
    foot_speed_m_s (N_LEGS,): world foot speed, NaN when the base velocity was not given;
    deviation_m (N_LEGS,): distance from the reference foot position, NaN without one;
    touchdown / liftoff (N_LEGS,) bool: the state changed at this update; external: the
    contacts came from the caller (the gait state).
    """
    stamp_s: float
    in_contact: np.ndarray
    normal_force_n: np.ndarray
    foot_force_B_n: np.ndarray
    foot_speed_m_s: np.ndarray
    deviation_m: np.ndarray
    touchdown: np.ndarray
    liftoff: np.ndarray
    external: bool = False


class ContactDetector:
    """Per-leg contact state machine on proprioceptive evidence (see the module docstring).

    Args:
        kinematics: `nabi_model.kinematics.LegKinematics` of the robot.
        config: thresholds.
        initial_contact: (N_LEGS,) bool, the state before the first update (standing: both).
        foot_kinematics: a `FootKinematics` shared with the estimator; default one of its own.
    """

    def __init__(self, kinematics, config: ContactDetectorConfig = ContactDetectorConfig(),
                 initial_contact=(True,) * N_LEGS, foot_kinematics: FootKinematics | None = None):
        if not isinstance(config, ContactDetectorConfig):
            raise ValueError(f"config must be a ContactDetectorConfig, got {type(config).__name__}")
        self.config = config
        self._feet = foot_kinematics or FootKinematics(kinematics)
        self._lambda2 = config.jacobian_damping_m ** 2
        self.reset(initial_contact)

    def reset(self, initial_contact=(True,) * N_LEGS, stamp_s: float = -math.inf) -> None:
        """Forget the history; start in ``initial_contact`` (N_LEGS,) bool."""
        c = [bool(v) for v in initial_contact]
        if len(c) != N_LEGS:
            raise ValueError(f"initial_contact needs {N_LEGS} flags, got {initial_contact!r}")
        self._state = c
        self._since_state = [stamp_s] * N_LEGS    # when the current state began
        self._since_evidence = [None] * N_LEGS    # when evidence for switching began
        self._since_veto = [None] * N_LEGS        # when the foot speed began to overrule the force

    @property
    def in_contact(self) -> np.ndarray:
        return np.array(self._state, dtype=bool)

    def foot_forces_B(self, q_joints_rad, tau_joints_nm) -> np.ndarray:
        """Ground reaction on each foot in B, N, (N_LEGS, 3): f = -(J^T)^-1 tau (eq 3.1),
        as the damped least squares ``-(J J^T + lambda^2 I)^-1 J tau``."""
        _, J = self._feet.compute(np.asarray(q_joints_rad, dtype=float))
        return self._forces(J, np.asarray(tau_joints_nm, dtype=float))

    def _forces(self, J: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """f_i = -(J_i J_i^T + lambda^2 I)^-1 J_i tau_i per leg (J (N_LEGS, 3, 3), tau (6,)
        leg-major as JOINT_NAMES), the symmetric 3x3 solved by its adjugate in Python floats:
        at the IMU rate numpy's stacked solve cost more than the arithmetic."""
        return np.array(self._forces_list(J.tolist(), tau.tolist()))

    def _forces_list(self, Js: list, tau: list) -> list:
        lam2 = self._lambda2
        out = []
        for i in range(N_LEGS):
            (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = Js[i]   # the rows of J_i
            t0, t1, t2 = tau[3 * i:3 * i + 3]
            y0 = a0 * t0 + a1 * t1 + a2 * t2                      # J tau
            y1 = b0 * t0 + b1 * t1 + b2 * t2
            y2 = c0 * t0 + c1 * t1 + c2 * t2
            m00 = a0 * a0 + a1 * a1 + a2 * a2 + lam2              # A = J J^T + lambda^2 I
            m01 = a0 * b0 + a1 * b1 + a2 * b2
            m02 = a0 * c0 + a1 * c1 + a2 * c2
            m11 = b0 * b0 + b1 * b1 + b2 * b2 + lam2
            m12 = b0 * c0 + b1 * c1 + b2 * c2
            m22 = c0 * c0 + c1 * c1 + c2 * c2 + lam2
            A00, A01, A02 = m11 * m22 - m12 * m12, m02 * m12 - m01 * m22, m01 * m12 - m02 * m11
            A11, A12, A22 = m00 * m22 - m02 * m02, m01 * m02 - m00 * m12, m00 * m11 - m01 * m01
            d = -1.0 / (m00 * A00 + m01 * A01 + m02 * A02)       # (A positive definite)
            out.append([d * (A00 * y0 + A01 * y1 + A02 * y2), d * (A01 * y0 + A11 * y1 + A12 * y2),
                        d * (A02 * y0 + A12 * y1 + A22 * y2)])
        return out

    def update(self, stamp_s: float, q_joints_rad, dq_joints_rad_s, tau_joints_nm, *,
               R_WB=None, v_base_world_m_s=None, omega_base_rad_s=None, p_foot_ref_B=None,
               external_contact=None) -> ContactEstimate:
        """Evaluate the evidence and advance the state machines.

        Args:
            stamp_s: measurement time, s.
            q_joints_rad, dq_joints_rad_s, tau_joints_nm: (6,) JOINT_NAMES order, rad, rad/s,
                N m (the torque the actuators apply, K_T times current).
            R_WB: (3, 3) base orientation; without it the normal is the base z axis.
            v_base_world_m_s: (3,) base velocity in W (the estimator's); enables the foot
                speed test. omega_base_rad_s: (3,) base rate in B (default zero).
            p_foot_ref_B: (N_LEGS, 3) reference foot positions in B from the gait controller;
                enables the deviation test.
            external_contact: (N_LEGS,) bool from the gait state; overrides the evidence.
        """
        q = np.asarray(q_joints_rad, dtype=float)
        s, J = self._feet.compute(q)
        f_list = self._forces_list(J.tolist(), np.asarray(tau_joints_nm, dtype=float).tolist())
        if R_WB is not None:   # f_n = e_z . R_WB f_B
            z0, z1, z2 = np.asarray(R_WB, dtype=float)[2].tolist()
            fn = [z0 * f0 + z1 * f1 + z2 * f2 for f0, f1, f2 in f_list]
        else:
            fn = [f[2] for f in f_list]
        f_B, normal = np.array(f_list), np.array(fn)
        sp = self._foot_speeds(s, J, dq_joints_rad_s, R_WB, v_base_world_m_s, omega_base_rad_s)
        speed = np.array(sp)
        deviation = np.full(N_LEGS, np.nan)
        if p_foot_ref_B is not None:
            deviation = np.linalg.norm(s - np.asarray(p_foot_ref_B, dtype=float), axis=1)
        previous = list(self._state)
        if external_contact is not None:
            ext = [bool(v) for v in np.asarray(external_contact).ravel()]
            if len(ext) != N_LEGS:
                raise ValueError(f"external_contact needs {N_LEGS} flags, got {external_contact!r}")
            for i in range(N_LEGS):
                if ext[i] != self._state[i]:
                    self._state[i] = ext[i]
                    self._since_state[i] = stamp_s
                self._since_evidence[i] = None
        else:
            self._decide(stamp_s, fn, sp, deviation.tolist())
        state = np.array(self._state, dtype=bool)
        prev = np.array(previous, dtype=bool)
        return ContactEstimate(stamp_s, state, normal, f_B, speed, deviation, state & ~prev,
                               prev & ~state, external_contact is not None)

    @staticmethod
    def _foot_speeds(s, J, dq_joints_rad_s, R_WB, v_base_world_m_s, omega_base_rad_s) -> list:
        """Each foot's speed in W, |v_B + R_WB (J dq + w x s)| (the foot speed test of `update`);
        NaN for every foot without a base velocity."""
        sp = [math.nan] * N_LEGS
        if v_base_world_m_s is not None:   # |v_B + R_WB (J dq + w x s)| per foot, in floats
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = (
                np.asarray(R_WB, dtype=float).tolist() if R_WB is not None else np.eye(3).tolist())
            wx, wy, wz = ((0.0, 0.0, 0.0) if omega_base_rad_s is None
                          else np.asarray(omega_base_rad_s, dtype=float).tolist())
            vx, vy, vz = np.asarray(v_base_world_m_s, dtype=float).tolist()
            dq = np.asarray(dq_joints_rad_s, dtype=float).tolist()
            for i, ((a0, a1, a2), (b0, b1, b2), (c0, c1, c2)), (sx, sy, sz) in zip(
                    range(N_LEGS), J.tolist(), s.tolist()):
                d0, d1, d2 = dq[3 * i:3 * i + 3]
                ux = a0 * d0 + a1 * d1 + a2 * d2 + wy * sz - wz * sy
                uy = b0 * d0 + b1 * d1 + b2 * d2 + wz * sx - wx * sz
                uz = c0 * d0 + c1 * d1 + c2 * d2 + wx * sy - wy * sx
                ex = vx + r00 * ux + r01 * uy + r02 * uz
                ey = vy + r10 * ux + r11 * uy + r12 * uz
                ez = vz + r20 * ux + r21 * uy + r22 * uz
                sp[i] = math.sqrt(ex * ex + ey * ey + ez * ez)
        return sp

    def _decide(self, stamp_s: float, fn: list, sp: list, dev: list) -> None:
        """Advance each foot's state machine on the evidence (normal force ``fn``, foot speed
        ``sp``, deviation ``dev``, per foot; `update`)."""
        cfg = self.config
        for i in range(N_LEGS):
            moving = sp[i] > cfg.max_stance_foot_speed_m_s   # False when NaN (unknown)
            if moving and fn[i] > (cfg.force_off_n if self._state[i] else cfg.force_on_n):
                # the speed overrules a force that says "standing": for a moment (a flying
                # leg's torques), not for good (a base velocity that ran off)
                if self._since_veto[i] is None:
                    self._since_veto[i] = stamp_s
                moving = stamp_s - self._since_veto[i] <= cfg.max_speed_veto_s
            else:
                self._since_veto[i] = None
            deviated = dev[i] > cfg.deviation_on_m
            if self._state[i]:
                evidence = (fn[i] < cfg.force_off_n and not deviated) or moving
                debounce, dwell = cfg.liftoff_debounce_s, cfg.min_stance_s
            else:
                evidence = (fn[i] > cfg.force_on_n and not moving) or deviated
                debounce, dwell = cfg.touchdown_debounce_s, cfg.min_swing_s
            self._advance(i, evidence, stamp_s, debounce, dwell)

    def _advance(self, i: int, evidence: bool, stamp_s: float, debounce_s: float,
                 dwell_s: float) -> None:
        if not evidence:
            self._since_evidence[i] = None
            return
        if self._since_evidence[i] is None:
            self._since_evidence[i] = stamp_s
        if (stamp_s - self._since_evidence[i] >= debounce_s - 1e-9
                and stamp_s - self._since_state[i] >= dwell_s - 1e-9):
            self._state[i] = not self._state[i]
            self._since_state[i] = stamp_s
            self._since_evidence[i] = None

    def update_measurements(self, joints: JointMeasurements, **kwargs) -> ContactEstimate:
        """`update` with the fields of a JointMeasurements (torque_nm as the torque)."""
        return self.update(joints.stamp_s, joints.position_rad, joints.velocity_rad_s,
                           joints.torque_nm, **kwargs)
