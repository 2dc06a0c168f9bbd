"""One trial of Algorithm 1: one design, one control approach, one seeded initial guess.

run_trial returns a plain, JSON-ready record. Seeds: the design is drawn from (study seed,
design index), the guess from (study seed, design index, approach, trial index), so any trial can
be re-run alone. A SLIP-Raibert trial takes its apex height z0 and leg length l0 from the
trajectory-optimised trial of the same index when that converged (section 6.4), else from its
own seeded draw on Table 6.2.
"""
from __future__ import annotations

import dataclasses
import math

from nabi_study.core.design import MonopedDesign, sample_designs
from nabi_study.core.slip_raibert import SlipRaibertGains, optimise_slip_raibert
from nabi_study.core.trajopt import MeshConfig, solve_trajopt

APPROACHES = ("TO", "SR")  # trajectory-optimised, SLIP-Raibert


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """Everything that makes a study's trials what they are (a resumed run must match)."""

    seed: int = 0
    mesh_intervals: int = 6
    mesh_degree: int = 3
    ipopt_max_iter: int = 1500
    # SLSQP's iteration limit: the 17 SLIP-Raibert trials that converged in the first batch of
    # 10 x 5 took 5-29 iterations; the 3 that reached 60 cost 120 s each (BENCHMARKS.md)
    sr_max_iter: int = 40
    power: str = "per_joint"  # cot.POWER_MODES; "total" is eq 6.1 as printed (cot.py: why not)

    def mesh(self) -> MeshConfig:
        return MeshConfig(intervals=self.mesh_intervals, degree=self.mesh_degree,
                          max_iter=self.ipopt_max_iter, power=self.power)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class TrialSpec:
    design_index: int
    approach: str
    trial: int

    def __post_init__(self) -> None:
        if self.approach not in APPROACHES:
            raise ValueError(f"TrialSpec.approach must be one of {APPROACHES}, got {self.approach}")
        if self.design_index < 0 or self.trial < 0:
            raise ValueError(f"TrialSpec: negative index in {self}")

    @property
    def key(self) -> tuple[int, str, int]:
        return (self.design_index, self.approach, self.trial)


def design_of(config: StudyConfig, design_index: int) -> MonopedDesign:
    return sample_designs(design_index + 1, config.seed)[design_index]


def trial_seed(config: StudyConfig, spec: TrialSpec) -> list[int]:
    return [config.seed, spec.design_index, APPROACHES.index(spec.approach), spec.trial]


def _rounded(values, digits: int = 7):
    if isinstance(values, list):
        return [_rounded(v, digits) for v in values]
    if isinstance(values, float):
        return None if not math.isfinite(values) else float(f"{values:.{digits}g}")
    return values


def run_trial(config: StudyConfig, spec: TrialSpec, trajopt_record: dict | None = None) -> dict:
    """Run one trial and return its record (Algorithm 1, lines 6-13: `converged` False means
    the trial is discarded; `cot` is J_CoT, eq 6.1, of a converged trial)."""
    design = design_of(config, spec.design_index)
    seed = trial_seed(config, spec)
    record = {"design_index": spec.design_index, "approach": spec.approach, "trial": spec.trial,
              "seed": seed}
    if spec.approach == "TO":
        result = solve_trajopt(design, seed, config.mesh())
        record.update(
            converged=result.converged, cot=result.cot, solve_time_s=result.solve_time_s,
            status=result.status, iterations=result.iterations,
            x_step_m=result.x_step_m, t_step_s=result.t_step_s,
            max_constraint_violation=result.max_constraint_violation,
            worst_constraint=result.worst_constraint,
            solution={"phase_durations_s": result.phase_durations_s,
                      "apex_com_height_m": result.apex_com_height_m,
                      "apex_leg_length_m": result.apex_leg_length_m,
                      "trajectory": {k: _rounded(v) for k, v in result.trajectory.items()}})
    else:
        z0 = l0 = None
        if trajopt_record is not None and trajopt_record.get("converged"):
            z0 = trajopt_record["solution"]["apex_com_height_m"]
            l0 = trajopt_record["solution"]["apex_leg_length_m"]
        result = optimise_slip_raibert(design, seed, z0, l0, SlipRaibertGains(),
                                       max_iter=config.sr_max_iter, power=config.power)
        record.update(
            converged=result.converged, cot=result.cot, solve_time_s=result.solve_time_s,
            status=result.status, iterations=result.iterations, simulations=result.simulations,
            x_step_m=_rounded(result.x_step_m), t_step_s=_rounded(result.t_step_s),
            max_constraint_violation=_rounded(result.max_constraint_violation),
            solution={"variables": result.variables, "z0_m": result.z0_m, "l0_m": result.l0_m,
                      "z0_l0_from_trajopt": result.z0_l0_from_trajopt,
                      "phase_durations_s": result.phase_durations_s})
    return record
