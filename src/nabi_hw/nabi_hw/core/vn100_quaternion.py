"""The VN-100's frame change as quaternions (x, y, z, w order, scalar last). No I/O.

The quaternion product is the shared one (:func:`nabi_model.rotation.quat_mul_xyzw`); what is
the VN-100's own is the pair of fixed rotations between its NED/FRD frames and ROS's ENU/FLU::

    q_ENU_FLU = q_ENU_NED (x) q_NED_FRD (x) q_FRD_FLU
    q_ENU_NED = 180 deg about (1, 1, 0)/sqrt(2)   (x_E = y_N, y_E = x_N, z_E = -z_N)
    q_FRD_FLU = 180 deg about x                   (v_FRD = (x, -y, -z) of v_FLU)
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from nabi_model.rotation import quat_mul_xyzw


def quaternion_multiply(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    """Hamilton product ``a (x) b`` of quaternions in (x, y, z, w) order, as an array."""
    return np.array(quat_mul_xyzw(a, b))


_S = math.sqrt(0.5)
Q_ENU_NED = (_S, _S, 0.0, 0.0)
"""180 deg about (1, 1, 0)/sqrt(2): x_E = y_N, y_E = x_N, z_E = -z_N."""
Q_FRD_FLU = (1.0, 0.0, 0.0, 0.0)
"""180 deg about x."""


def quaternion_ned_frd_to_enu_flu(q_xyzw: Sequence[float]) -> np.ndarray:
    """Orientation of FRD in NED -> orientation of FLU in ENU, (x, y, z, w), w >= 0."""
    q = quaternion_multiply(quaternion_multiply(Q_ENU_NED, q_xyzw), Q_FRD_FLU)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q
