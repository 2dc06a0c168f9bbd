"""Small SO(3) helpers for the estimators: skew matrices, the exponential and logarithm maps, the
right Jacobian, heading helpers. numpy only, no ROS. The quaternion <-> rotation matrix
conversions are nabi_model.rotation's, imported here for the estimators that take them from
this module.

Conventions (dissertation 4.2.2, Bloesch et al. 2012): ``R_WB`` maps base-frame vectors into the
world frame (``v_W = R_WB v_B``; this is C(q_BW)^T of the dissertation). Quaternions are Hamilton,
stored (x, y, z, w) as in ROS messages. ``exp_so3(phi)`` is the rotation of the rotation vector
``phi`` [rad]; ``right_jacobian(phi)`` satisfies ``exp(phi + d) ~= exp(phi) exp(J_r(phi) d)``.

The ``*_flat`` functions work on Python floats and return row-major lists of nine: they run in the
filter's hot path, where building a 3x3 from scalar formulas beats a chain of tiny numpy calls.
"""
from __future__ import annotations

import math

import numpy as np

from nabi_model.rotation import matrix_to_quat_xyzw, quat_xyzw_to_matrix  # noqa: F401 (re-exported)

_SMALL_ANGLE_SQ = 1e-10
"""Below this squared angle [rad^2] the Rodrigues coefficients use their Taylor series."""


def skew(v) -> np.ndarray:
    """The 3x3 cross-product matrix: ``skew(a) @ b == np.cross(a, b)``."""
    x, y, z = (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _rodrigues_coefficients(t2: float) -> tuple[float, float, float]:
    """a = sin t / t, b = (1 - cos t) / t^2, c = (t - sin t) / t^3 for t^2 = t2."""
    if t2 < _SMALL_ANGLE_SQ:
        return 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    t = math.sqrt(t2)
    s = math.sin(t)
    return s / t, (1.0 - math.cos(t)) / t2, (t - s) / (t2 * t)


def exp_jr_flat(x: float, y: float, z: float) -> tuple[list, list]:
    """``exp_so3`` and ``right_jacobian`` of the rotation vector (x, y, z), as row-major lists.

    With K = skew(phi) and K^2 = phi phi^T - t^2 I (t = |phi|):
    exp = I + a K + b K^2 and J_r = I - b K + c K^2 (a, b, c as in `_rodrigues_coefficients`).
    """
    t2 = x * x + y * y + z * z
    a, b, c = _rodrigues_coefficients(t2)
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    d = 1.0 - b * t2
    ax, ay, az = a * x, a * y, a * z
    exp = [d + b * xx, b * xy - az, b * xz + ay,
           b * xy + az, d + b * yy, b * yz - ax,
           b * xz - ay, b * yz + ax, d + b * zz]
    e = 1.0 - c * t2
    bx, by, bz = b * x, b * y, b * z
    jr = [e + c * xx, c * xy + bz, c * xz - by,
          c * xy - bz, e + c * yy, c * yz + bx,
          c * xz + by, c * yz - bx, e + c * zz]
    return exp, jr


def exp_flat(x: float, y: float, z: float) -> list:
    """``exp_so3`` of the rotation vector (x, y, z) as a row-major list of nine."""
    t2 = x * x + y * y + z * z
    a, b, _ = _rodrigues_coefficients(t2)
    d = 1.0 - b * t2
    ax, ay, az = a * x, a * y, a * z
    bx, by = b * x, b * y
    return [d + bx * x, bx * y - az, bx * z + ay,
            bx * y + az, d + by * y, by * z - ax,
            bx * z - ay, by * z + ax, d + b * z * z]


def exp_so3(phi) -> np.ndarray:
    """Rotation matrix of the rotation vector ``phi`` [rad], shape (3,) -> (3, 3)."""
    x, y, z = (float(c) for c in phi)
    return np.array(exp_jr_flat(x, y, z)[0]).reshape(3, 3)


def right_jacobian(phi) -> np.ndarray:
    """Right Jacobian of SO(3) at ``phi`` [rad], shape (3, 3)."""
    x, y, z = (float(c) for c in phi)
    return np.array(exp_jr_flat(x, y, z)[1]).reshape(3, 3)


def log_so3(R) -> np.ndarray:
    """Rotation vector [rad] of the rotation matrix ``R`` (3, 3), angle in [0, pi]."""
    R = np.asarray(R, dtype=float)
    cos_t = min(1.0, max(-1.0, 0.5 * (np.trace(R) - 1.0)))
    t = math.acos(cos_t)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if t < 1e-6:
        return 0.5 * w
    if math.pi - t < 1e-3:  # near pi sin(t) -> 0: the axis from the symmetric part
        B = 0.5 * (R + R.T) - cos_t * np.eye(3)  # = (1 - cos t) n n^T
        k = int(np.argmax(np.diag(B)))
        n = B[:, k] / math.sqrt(max(1e-300, (1.0 - cos_t) * B[k, k]))
        return t * (n if float(n @ w) >= 0.0 else -n)
    return (t / (2.0 * math.sin(t))) * w


def yaw_of(R) -> float:
    """Heading [rad] of R_WB: the angle of the base x axis projected on the world x-y plane."""
    return math.atan2(R[1][0], R[0][0])


def rot_z(yaw_rad: float) -> np.ndarray:
    """Rotation about the world z axis by ``yaw_rad``."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
