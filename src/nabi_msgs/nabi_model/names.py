"""Names shared by every package (robot.md, "Shared conventions")."""

LEG_NAMES = ("front", "back")
"""Legs, in joint order. Anything done per leg iterates over this; nothing is written twice."""

JOINTS_PER_LEG = ("hip_yaw", "hip_pitch", "knee")

JOINT_NAMES = tuple(f"{leg}_{joint}" for leg in LEG_NAMES for joint in JOINTS_PER_LEG)
"""front_hip_yaw, front_hip_pitch, front_knee, back_hip_yaw, back_hip_pitch, back_knee."""

GAIT_NAMES = ("passive", "stand", "pronk", "jump", "walk", "sit",
              "walk_dual_impedance", "walk_zmp")
"""Gait names accepted by gait/set and `scripts/nabi sim --gait` (robot.md)."""


def leg_joint_names(leg: str) -> tuple[str, ...]:
    """The three joint names of one leg, hip yaw first."""
    if leg not in LEG_NAMES:
        raise ValueError(f"unknown leg {leg!r}; legs are {LEG_NAMES}")
    return tuple(f"{leg}_{joint}" for joint in JOINTS_PER_LEG)


def foot_site_name(leg: str) -> str:
    """MJCF site at the centre of the foot capsule (the point foot of section 3.4.1)."""
    if leg not in LEG_NAMES:
        raise ValueError(f"unknown leg {leg!r}; legs are {LEG_NAMES}")
    return f"{leg}_foot"


IMU_SITE_NAME = "imu"
BASE_BODY_NAME = "base_link"
KEYFRAME_NAMES = ("stand", "pronk", "rest")
"""Keyframes of the model: nominal standing stance, lowered pronking stance (section 5.4.1),
and sitting at rest on the ground (where stand-up starts)."""
