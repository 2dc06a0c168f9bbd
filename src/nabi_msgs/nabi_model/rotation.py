"""Quaternions, rotation matrices and roll-pitch-yaw: the one place for their formulas, shared
by the controller, the estimators, the simulator, the model tools and the log analysis. numpy
only, no ROS.

Conventions (dissertation 4.2.2, Bloesch et al. 2012): quaternions are Hamilton; every function
names the order it takes or returns: ``xyzw`` as ROS messages and pinocchio store them,
``wxyz`` as MuJoCo (qpos, mocap_quat, MJCF) does. The matrix R of a quaternion maps vectors of
the rotated (base, child) frame into the reference (world, parent) frame, ``v_W = R_WB v_B``
(C(q_BW)^T of the dissertation). Roll, pitch, yaw are ZYX Euler angles, R = Rz(yaw) Ry(pitch)
Rx(roll) about fixed axes (REP-103, a URDF origin's rpy); pitch is positive nose down.

The scalar functions work on Python floats (at the estimator's and controller's 1 kHz a chain
of tiny numpy calls costs more than the formulas); the ``quats_*`` functions take (N, 4)
arrays. Each keeps the arithmetic of the code it came from, to the bit (nabi_msgs/test/test_rotation.py).
"""
from __future__ import annotations

import math

import numpy as np


# --- quaternion -> rotation matrix ------------------------------------------------------------

def unit_quat_xyzw_to_matrix(q) -> np.ndarray:
    """R (3, 3) of a unit Hamilton quaternion (x, y, z, w), taken as it is (not normalised):
    for a quaternion from a filter or a message that keeps it unit."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_xyzw_to_matrix(q) -> np.ndarray:
    """R (3, 3) of a Hamilton quaternion (x, y, z, w); normalised first.

    Raises:
        ValueError: the quaternion is not 4 finite numbers of non-zero norm.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (4,):
        raise ValueError(f"quaternion must be 4 finite numbers of non-zero norm, got {q!r}")
    x, y, z, w = q.tolist()  # plain floats: at the IMU rate, numpy's per-call cost dominated
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(n) and n > 1e-9):
        raise ValueError(f"quaternion must be 4 finite numbers of non-zero norm, got {q!r}")
    return unit_quat_xyzw_to_matrix((x / n, y / n, z / n, w / n))


def quat_wxyz_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """R (3, 3) of a quaternion (w, x, y, z) (an ndarray, e.g. MuJoCo's qpos[3:7]), normalised
    first."""
    w, x, y, z = quat_wxyz / np.linalg.norm(quat_wxyz)
    return unit_quat_xyzw_to_matrix((x, y, z, w))


def quats_xyzw_to_matrices(q_xyzw: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions x, y, z, w (normalised first) -> (N, 3, 3) rotation matrices."""
    q = np.asarray(q_xyzw, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)


# --- rotation matrix -> quaternion ------------------------------------------------------------

def matrix_to_quat_xyzw(R) -> np.ndarray:
    """Hamilton quaternion (x, y, z, w), w >= 0, of the rotation matrix ``R`` (3, 3)."""
    m = np.asarray(R, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    out = np.array(q)
    out /= np.linalg.norm(out)
    return -out if out[3] < 0.0 else out


# --- roll, pitch, yaw -------------------------------------------------------------------------

def _roll_pitch_yaw_of_unit(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """ZYX Euler angles [rad] of the unit quaternion (x, y, z, w)."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_xyzw_to_roll_pitch_yaw(q) -> tuple[float, float, float]:
    """ZYX Euler angles (roll about x, pitch about y, yaw about z; R = Rz Ry Rx) [rad] of a
    quaternion (x, y, z, w), normalised first. Pitch is positive nose down (right-hand rule
    about +y).

    Raises:
        ValueError: the quaternion is zero.
    """
    x, y, z, w = (float(c) for c in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0.0:
        raise ValueError("orientation quaternion is zero")
    return _roll_pitch_yaw_of_unit(x / n, y / n, z / n, w / n)


def quat_wxyz_to_rpy(quat_wxyz) -> np.ndarray:
    """URDF roll, pitch, yaw (rad; R = Rz(yaw) Ry(pitch) Rx(roll), fixed axes) of a quaternion
    (w, x, y, z), normalised first. Shape (3,)."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=float) / np.linalg.norm(quat_wxyz)
    return np.array(_roll_pitch_yaw_of_unit(x, y, z, w))


def quats_xyzw_to_roll_pitch_yaw(q_xyzw: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions x, y, z, w -> (N, 3) roll, pitch, yaw [rad] (ZYX convention, REP-103),
    through their rotation matrices."""
    R = quats_xyzw_to_matrices(q_xyzw)
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    pitch = -np.arcsin(np.clip(R[:, 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    return np.stack([roll, pitch, yaw], axis=1)


def quat_wxyz_from_roll_pitch(roll_rad: float, pitch_rad: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of R = Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(roll_rad / 2), np.sin(roll_rad / 2)
    cp, sp = np.cos(pitch_rad / 2), np.sin(pitch_rad / 2)
    return np.array([cp * cr, cp * sr, sp * cr, -sp * sr])


# --- quaternion algebra -----------------------------------------------------------------------

def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """(w, x, y, z) -> (x, y, z, w), a new array."""
    return np.array([q[1], q[2], q[3], q[0]])


def quat_mul_xyzw(a, b) -> tuple[float, float, float, float]:
    """Hamilton product a (x) b of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def quat_xyzw_from_rotvec(phi) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of the rotation vector phi [rad]."""
    angle = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    if angle < 1e-12:
        return (0.5 * phi[0], 0.5 * phi[1], 0.5 * phi[2], 1.0)
    s = math.sin(0.5 * angle) / angle
    return (phi[0] * s, phi[1] * s, phi[2] * s, math.cos(0.5 * angle))


def rotate_by_quat_wxyz(quat_wxyz, v) -> np.ndarray:
    """v (3,) rotated by the unit quaternion (w, x, y, z): v + 2 u x (u x v + w v), u = (x, y, z)."""
    w, x, y, z = quat_wxyz
    u = np.array([x, y, z])
    v = np.asarray(v, dtype=float)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)
