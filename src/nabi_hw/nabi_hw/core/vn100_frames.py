"""VN-100 frames to ROS frames (REP-103). No I/O.

The device reports orientation of its body frame FRD (x forward, y right, z down) in NED
(north, east, down). ROS (REP-103) wants FLU in ENU::

    q_ENU_FLU = q_ENU_NED (x) q_NED_FRD (x) q_FRD_FLU
    q_ENU_NED = 180 deg about (1, 1, 0)/sqrt(2)   (x_E = y_N, y_E = x_N, z_E = -z_N)
    q_FRD_FLU = 180 deg about x                   (v_FRD = (x, -y, -z) of v_FLU)

(the quaternions in :mod:`.vn100_quaternion`), and body vectors (angular rate, acceleration)
map FRD -> FLU as ``(x, -y, -z)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .vn100_binary import Vn100Sample
from .vn100_quaternion import quaternion_multiply, quaternion_ned_frd_to_enu_flu


def vector_frd_to_flu(v: Sequence[float]) -> np.ndarray:
    """A body-frame vector (angular rate, acceleration) from FRD to FLU: (x, -y, -z)."""
    return np.array((v[0], -v[1], -v[2]), dtype=float)


def ypr_deg_to_quaternion_ned_frd(ypr_deg: Sequence[float]) -> np.ndarray:
    """VectorNav yaw, pitch, roll (deg; Z-Y-X intrinsic, NED) -> quaternion (x, y, z, w)."""
    y, p, r = (math.radians(a) / 2.0 for a in ypr_deg)
    qz = (0.0, 0.0, math.sin(y), math.cos(y))
    qy = (0.0, math.sin(p), 0.0, math.cos(p))
    qx = (math.sin(r), 0.0, 0.0, math.cos(r))
    return quaternion_multiply(quaternion_multiply(qz, qy), qx)


@dataclass(frozen=True)
class ImuReading:
    """A sample in ROS frames (REP-103): orientation of FLU in ENU, body vectors in FLU.

    Arrays are float64: ``orientation_xyzw`` (4,) or None when the output has no orientation,
    ``angular_velocity_rad_per_s`` (3,), ``linear_acceleration_m_per_s2`` (3,) (specific force:
    +9.81 on z when level and still), ``stamp_ns`` host time.
    """

    stamp_ns: int | None
    orientation_xyzw: np.ndarray | None
    angular_velocity_rad_per_s: np.ndarray | None
    linear_acceleration_m_per_s2: np.ndarray | None


def to_enu_flu(sample: Vn100Sample) -> ImuReading:
    """Convert a device sample (NED/FRD) to ROS frames. Orientation comes from the quaternion
    field, else from YawPitchRoll, else None (the node then sets orientation covariance -1);
    a quaternion that is not finite or far from unit norm also gives None."""
    q = None
    if sample.quaternion_xyzw is not None:
        norm = math.sqrt(math.fsum(v * v for v in sample.quaternion_xyzw))
        if 0.5 < norm < 1.5:  # False for NaN and inf too: an invalid attitude is no attitude
            q = quaternion_ned_frd_to_enu_flu(sample.quaternion_xyzw)
    elif sample.ypr_deg is not None and all(math.isfinite(a) for a in sample.ypr_deg):
        q = quaternion_ned_frd_to_enu_flu(ypr_deg_to_quaternion_ned_frd(sample.ypr_deg))
    rate = sample.angular_rate_rad_per_s
    if rate is None:
        rate = sample.imu_gyro_rad_per_s
    acc = sample.accel_m_per_s2
    if acc is None:
        acc = sample.imu_accel_m_per_s2
    return ImuReading(sample.host_time_ns, q,
                      None if rate is None else vector_frd_to_flu(rate),
                      None if acc is None else vector_frd_to_flu(acc))
