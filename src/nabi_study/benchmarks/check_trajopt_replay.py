"""How faithful are the trajectory-optimised solutions: their torques replayed open loop.

For each design and mesh, solves one trial (seed [seed, design, 0, 0]) and integrates the
flight dynamics of each flight phase from the solution's state at the phase start with the
solution's torques interpolated linearly between collocation points (RK45, rtol 1e-10), then
prints the hip, foot and joint-angle errors at the phase's end against the collocated state,
and the CoT. The collocation enforces the dynamics only at its points and its torques may switch
inside an interval, so errors grow with the swing; the mesh's effect on the CoT shows beside.

    scripts/nabi dev python src/nabi_study/benchmarks/check_trajopt_replay.py [--designs 3]
        [--meshes 6,10]
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from nabi_study.core.design import sample_designs
from nabi_study.core.dynamics import monoped_dynamics
from nabi_study.core.trajopt import PHASES, MeshConfig, replay_flight_phase, solve_trajopt


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--designs", type=int, default=3)
    parser.add_argument("--meshes", default="6,10")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    dyn = monoped_dynamics()
    print("| intervals | design | phase | CoT | hip error (mm) | foot error (mm) | joint error (mrad) |")
    print("|---|---|---|---|---|---|---|")
    for intervals in (int(k) for k in args.meshes.split(",")):
        for index, design in enumerate(sample_designs(args.designs, args.seed)):
            p = design.as_vector()
            result = solve_trajopt(design, [args.seed, index, 0, 0], MeshConfig(intervals=intervals))
            if not result.converged:
                print(f"| {intervals} | {index} | - | not converged ({result.status}) | | | |")
                continue
            q = np.asarray(result.trajectory["q"])
            for phase in (0, 2):
                end, last = replay_flight_phase(design, result.trajectory, phase)
                hip = 1000 * np.linalg.norm(end[:2] - q[:2, last])
                foot = 1000 * np.linalg.norm(np.array(dyn.foot(end[:5], p)).ravel()
                                             - np.array(dyn.foot(q[:, last], p)).ravel())
                joints = 1000 * np.abs(end[3:5] - q[3:5, last]).max()
                print(f"| {intervals} | {index} | {PHASES[phase]} | {result.cot:.3f} | {hip:.1f} | "
                      f"{foot:.1f} | {joints:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
