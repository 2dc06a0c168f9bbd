"""Three-link monoped designs: the dimensionless design space of Table 6.1 and its sampler.

A design is drawn by sampling every dimensionless parameter of Table 6.1 uniformly between its
bounds (section 6.3, "Three-Link Monoped") and converting to physical parameters. Table 6.1 has
no CoM offset of the body: the body's CoM is taken at the hip (`c0_m = 0`), as in Raibert's
hopper; the dynamics keep `c0_m` as a parameter so that the tests can exercise it.

The Froude number sets the average horizontal speed of a step (sections 6.4, 6.5):
Fr = v_avg^2 / (g (L1 + L2)), the leg length being its full extension.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

GRAVITY_M_S2 = 9.81

# Table 6.1: name -> (min, max); ratios as fractions (the table prints percent).
TABLE_6_1 = {
    "m0_kg": (1.0, 10.0),
    "L0_m": (0.5, 1.5),
    "thigh_length_share": (0.333, 0.666),  # L1 / (L1 + L2)
    "leg_length_share": (0.333, 0.500),  # (L1 + L2) / (L1 + L2 + L0)
    "thigh_mass_share": (0.333, 0.800),  # m1 / (m1 + m2)
    "leg_mass_share": (0.100, 0.250),  # (m1 + m2) / (m1 + m2 + m0)
    "body_gyration_ratio": (0.333, 0.666),  # sqrt(I0 / (m0 L0^2))
    "thigh_gyration_ratio": (0.200, 0.666),  # sqrt(I1 / (m1 L1^2))
    "shank_gyration_ratio": (0.200, 0.666),  # sqrt(I2 / (m2 L2^2))
    "thigh_com_ratio": (0.25, 0.75),  # c1 / L1
    "shank_com_ratio": (0.25, 0.75),  # c2 / L2
    "froude": (1.0, 2.0),  # Fr
}


@dataclasses.dataclass(frozen=True)
class MonopedDesign:
    """Physical parameters of one three-link monoped (Fig 6.1), SI units.

    Link 0 is the body, 1 the thigh (hip to knee), 2 the shank (knee to foot). c1_m, c2_m are the
    distances from the link's proximal joint to its CoM along the link; c0_m is the body CoM's
    offset from the hip along the body axis. I*_kg_m2 are moments of inertia about the link CoM.
    """

    m0_kg: float
    m1_kg: float
    m2_kg: float
    L0_m: float
    L1_m: float
    L2_m: float
    c0_m: float
    c1_m: float
    c2_m: float
    I0_kg_m2: float
    I1_kg_m2: float
    I2_kg_m2: float
    froude: float
    g_m_s2: float = GRAVITY_M_S2

    def __post_init__(self) -> None:
        positive = ("m0_kg", "m1_kg", "m2_kg", "L0_m", "L1_m", "L2_m", "I0_kg_m2", "I1_kg_m2",
                    "I2_kg_m2", "froude", "g_m_s2")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"MonopedDesign.{name} must be finite and > 0, got {value}")
        if not 0.0 <= self.c1_m <= self.L1_m or not 0.0 <= self.c2_m <= self.L2_m:
            raise ValueError("MonopedDesign: the leg CoMs must lie on their links (0 <= c <= L)")

    @property
    def mass_kg(self) -> float:
        """M, the total mass."""
        return self.m0_kg + self.m1_kg + self.m2_kg

    @property
    def leg_length_m(self) -> float:
        """L1 + L2, the leg at full extension."""
        return self.L1_m + self.L2_m

    @property
    def v_avg_m_s(self) -> float:
        """The average horizontal speed of a step, from the Froude number."""
        return math.sqrt(self.froude * self.g_m_s2 * self.leg_length_m)

    @property
    def torque_limit_nm(self) -> float:
        """Gamma = g (L1 + L2)(m0 + m1 + m2) (Table 6.3): the torque limit of each actuator."""
        return self.g_m_s2 * self.leg_length_m * self.mass_kg

    def as_vector(self) -> np.ndarray:
        """The parameter vector the symbolic dynamics take (dynamics.DESIGN_FIELDS order)."""
        from nabi_study.core.dynamics import DESIGN_FIELDS
        return np.array([getattr(self, name) for name in DESIGN_FIELDS], dtype=float)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def design_from_ratios(ratios: dict) -> MonopedDesign:
    """Physical parameters from the dimensionless ones of Table 6.1 (keys of TABLE_6_1)."""
    missing = set(TABLE_6_1) - set(ratios)
    if missing:
        raise ValueError(f"design_from_ratios: missing {sorted(missing)}")
    m0, L0 = ratios["m0_kg"], ratios["L0_m"]
    leg = ratios["leg_length_share"] * L0 / (1.0 - ratios["leg_length_share"])  # L1 + L2
    L1 = ratios["thigh_length_share"] * leg
    L2 = leg - L1
    leg_mass = ratios["leg_mass_share"] * m0 / (1.0 - ratios["leg_mass_share"])  # m1 + m2
    m1 = ratios["thigh_mass_share"] * leg_mass
    m2 = leg_mass - m1
    return MonopedDesign(
        m0_kg=m0, m1_kg=m1, m2_kg=m2, L0_m=L0, L1_m=L1, L2_m=L2,
        c0_m=0.0, c1_m=ratios["thigh_com_ratio"] * L1, c2_m=ratios["shank_com_ratio"] * L2,
        I0_kg_m2=m0 * (ratios["body_gyration_ratio"] * L0) ** 2,
        I1_kg_m2=m1 * (ratios["thigh_gyration_ratio"] * L1) ** 2,
        I2_kg_m2=m2 * (ratios["shank_gyration_ratio"] * L2) ** 2,
        froude=ratios["froude"])


def sample_ratios(rng: np.random.Generator) -> dict:
    """One draw of every dimensionless parameter, uniform on its Table 6.1 interval."""
    return {name: float(rng.uniform(low, high)) for name, (low, high) in TABLE_6_1.items()}


def sample_designs(count: int, seed: int) -> list[MonopedDesign]:
    """`count` designs from one seeded generator (Algorithm 1, line 2); design i depends only
    on (seed, i), so a larger study begins with the designs of a smaller one."""
    if count < 0:
        raise ValueError(f"sample_designs: count must be >= 0, got {count}")
    return [design_from_ratios(sample_ratios(np.random.default_rng([seed, index])))
            for index in range(count)]


def design_ratios(design: MonopedDesign) -> dict:
    """The Table 6.1 ratios of a design (the inverse of design_from_ratios)."""
    leg = design.L1_m + design.L2_m
    leg_mass = design.m1_kg + design.m2_kg
    return {
        "m0_kg": design.m0_kg,
        "L0_m": design.L0_m,
        "thigh_length_share": design.L1_m / leg,
        "leg_length_share": leg / (leg + design.L0_m),
        "thigh_mass_share": design.m1_kg / leg_mass,
        "leg_mass_share": leg_mass / (leg_mass + design.m0_kg),
        "body_gyration_ratio": math.sqrt(design.I0_kg_m2 / (design.m0_kg * design.L0_m ** 2)),
        "thigh_gyration_ratio": math.sqrt(design.I1_kg_m2 / (design.m1_kg * design.L1_m ** 2)),
        "shank_gyration_ratio": math.sqrt(design.I2_kg_m2 / (design.m2_kg * design.L2_m ** 2)),
        "thigh_com_ratio": design.c1_m / design.L1_m,
        "shank_com_ratio": design.c2_m / design.L2_m,
        "froude": design.froude,
    }
