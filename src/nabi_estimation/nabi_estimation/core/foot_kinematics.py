"""Both feet's positions and Jacobians in the base frame from one pinocchio pass. No ROS.

The same quantities as `nabi_model.kinematics.LegKinematics.p_foot_B` / `J_foot_B` (eq 4.60,
J_kin,i = d f_kin,i / d alpha_i; eq 3.1's J_c), on the same reduced model, but computed together:
one `computeJointJacobians` (forward kinematics and every joint Jacobian), one frame update, and
a read of each foot frame. The estimators call this at the IMU rate, where LegKinematics' one
kinematics pass per quantity costs three times as long. The tests check that the two agree.
"""
from __future__ import annotations

import numpy as np

from nabi_model.names import LEG_NAMES, foot_site_name, leg_joint_names


class FootKinematics:
    """Evaluate ``p_foot_B`` (N_LEGS, 3), m, and ``J_foot_B`` (N_LEGS, 3, 3), m/rad, together.

    Args:
        kinematics: a `LegKinematics`; its reduced (fixed-base) pinocchio model is used with a
            pinocchio Data of this object's own.

    ``compute(q)`` fills and returns the arrays `p_foot_B` and `J_foot_B` (overwritten at each
    call; copy them to keep them). With ``rotations`` set, the foot frames' orientations go to
    `R_B_foot` as well. A call with the same angles as the last one returns the stored results,
    so the contact detector and the estimators can share one instance and one pinocchio pass per
    joint measurement (which also keeps one pinocchio Data warm in the cache). Not thread-safe.
    """

    def __init__(self, kinematics, rotations: bool = False):
        import pinocchio as pin

        self._pin = pin
        self.kinematics = kinematics
        self.model = kinematics.model
        self._data = self.model.createData()
        self._frames = [self.model.getFrameId(foot_site_name(leg)) for leg in LEG_NAMES]
        self._cols = []
        for leg in LEG_NAMES:
            idx = [self.model.joints[self.model.getJointId(j)].idx_v for j in leg_joint_names(leg)]
            contiguous = idx == list(range(idx[0], idx[0] + len(idx)))
            self._cols.append(slice(idx[0], idx[-1] + 1) if contiguous else np.array(idx))
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self.p_foot_B = np.zeros((len(LEG_NAMES), 3))
        self.J_foot_B = np.zeros((len(LEG_NAMES), 3, 3))
        self.R_B_foot = np.zeros((len(LEG_NAMES), 3, 3))
        self._rotations = bool(rotations)
        self._key = None

    @property
    def rotations(self) -> bool:
        """Whether `compute` also fills `R_B_foot`."""
        return self._rotations

    @rotations.setter
    def rotations(self, value: bool) -> None:
        if value and not self._rotations:
            self._key = None
        self._rotations = bool(value)

    def compute(self, q_joints_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Foot positions and Jacobians for the six joint angles (JOINT_NAMES order, rad), and
        with `rotations` the foot frames' orientations in B (the tibia's: the site has no
        rotation of its own) in `R_B_foot` (N_LEGS, 3, 3)."""
        q = np.asarray(q_joints_rad, dtype=float)
        key = q.tobytes()
        if key == self._key:
            return self.p_foot_B, self.J_foot_B
        pin, model, data = self._pin, self.model, self._data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        oMf = data.oMf
        rotations = self._rotations
        for i, frame in enumerate(self._frames):
            placement = oMf[frame]
            self.p_foot_B[i] = placement.translation
            if rotations:
                self.R_B_foot[i] = placement.rotation
            J6 = pin.getFrameJacobian(model, data, frame, self._lwa)
            self.J_foot_B[i] = J6[:3, self._cols[i]]
        self._key = key
        return self.p_foot_B, self.J_foot_B

    def foot_velocity_B(self, dq_joints_rad_s: np.ndarray) -> np.ndarray:
        """v_foot_B = J_foot_B dq_leg (N_LEGS, 3), m/s, from the last `compute`."""
        dq = np.asarray(dq_joints_rad_s, dtype=float)
        return np.einsum("lij,lj->li", self.J_foot_B, dq.reshape(len(LEG_NAMES), 3))
