"""Quaternion helpers of the VN-100 frame change (x, y, z, w order, scalar last). No I/O.

Kept apart so that they can move to the shared rotation module as they are::

    q_ENU_FLU = q_ENU_NED (x) q_NED_FRD (x) q_FRD_FLU
    q_ENU_NED = 180 deg about (1, 1, 0)/sqrt(2)   (x_E = y_N, y_E = x_N, z_E = -z_N)
    q_FRD_FLU = 180 deg about x                   (v_FRD = (x, -y, -z) of v_FLU)
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def quaternion_multiply(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    """Hamilton product ``a (x) b`` of quaternions in (x, y, z, w) order."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array((aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz))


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
