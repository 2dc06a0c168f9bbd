"""The robot's link frames for tf: what robot_state_publisher computes from a URDF and the joint
states, here with pinocchio's forward kinematics of the MJCF (the URDF of nabi_model.urdf has
the same links, joints and placements; a test checks it). No ROS.

The frames are the MJCF's bodies (the URDF's links: ``base_link``, ``front_hip``,
``front_femur``, ``front_tibia``, the back leg's) and its sites (fixed links ``imu``,
``front_foot``, ``back_foot``). Each hinge gives the transform from its parent body to its
body, which moves with the joint angle (tf's ``/tf``); each site a constant transform from its
body (``/tf_static``). A transform (translation t, rotation q) carries child-frame coordinates
into the parent frame, p_parent = R(q) p_child + t, as tf2's TransformStamped does.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from nabi_model.errors import ModelError
from nabi_model.names import JOINT_NAMES

if TYPE_CHECKING:  # pragma: no cover - typing only
    import pinocchio


def _quat_xyzw(rotation: np.ndarray) -> list[float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix."""
    import pinocchio as pin
    return pin.Quaternion(rotation).coeffs().tolist()


class LinkFrames:
    """The transforms of the robot's frame tree from its joint angles (pinocchio model of the
    MJCF, nabi_model.model.load_pinocchio).

    Attributes:
        joint_frames: (parent, child) frame names of each hinge, in JOINT_NAMES order.
        fixed_frames: (parent, child) frame names of each site, in the model's order.
    """

    def __init__(self, pin_model: pinocchio.Model):
        import pinocchio as pin
        self.model = pin_model
        self.data = pin_model.createData()
        bodies = {}  # joint id -> its body frame's name (a body frame at its joint's origin)
        for frame in pin_model.frames:
            if frame.type == pin.FrameType.BODY:
                if not frame.placement.isIdentity(1e-12):
                    raise ModelError(f"body {frame.name}: not at its joint's origin (a tf frame "
                                     "of a link is its joint's)")
                bodies.setdefault(frame.parentJoint, frame.name)
        self._joint_ids = []
        joint_frames = []
        for name in JOINT_NAMES:
            j = pin_model.getJointId(name)
            if j >= pin_model.njoints or j not in bodies or pin_model.parents[j] not in bodies:
                raise ModelError(f"joint {name}: no body on it or above it in the pinocchio model")
            self._joint_ids.append(j)
            joint_frames.append((bodies[pin_model.parents[j]], bodies[j]))
        self.joint_frames = tuple(joint_frames)
        fixed, self._fixed = [], []
        for frame in pin_model.frames:
            if frame.type == pin.FrameType.OP_FRAME:
                fixed.append((bodies[frame.parentJoint], frame.name))
                self._fixed.append((frame.placement.translation.tolist(),
                                    _quat_xyzw(frame.placement.rotation)))
        self.fixed_frames = tuple(fixed)
        self._q = pin.neutral(pin_model)

    def fixed_transforms(self) -> tuple[list[list[float]], list[list[float]]]:
        """(translations, rotations_xyzw) of fixed_frames: one [x, y, z] (m) and one
        [x, y, z, w] each."""
        return [t for t, _ in self._fixed], [r for _, r in self._fixed]

    def joint_transforms(self, q_joints_rad) -> tuple[list[list[float]], list[list[float]]]:
        """(translations, rotations_xyzw) of joint_frames at the joint angles `q_joints_rad`
        (shape (6,), rad, JOINT_NAMES order): pinocchio's forward kinematics, each joint's
        placement in its parent body (data.liMi).

        Raises:
            ValueError: q_joints_rad is not 6 finite angles.
        """
        import pinocchio as pin
        q_joints = np.asarray(q_joints_rad, dtype=float)
        if q_joints.shape != (len(JOINT_NAMES),) or not np.all(np.isfinite(q_joints)):
            raise ValueError(f"joint angles must be {len(JOINT_NAMES)} finite values, got {q_joints_rad!r}")
        self._q[7:] = q_joints
        pin.forwardKinematics(self.model, self.data, self._q)
        translations, rotations = [], []
        for j in self._joint_ids:
            placement = self.data.liMi[j]
            translations.append(placement.translation.tolist())
            rotations.append(_quat_xyzw(placement.rotation))
        return translations, rotations
