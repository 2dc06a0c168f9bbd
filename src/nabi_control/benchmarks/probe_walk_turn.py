"""Walking turns, probed on the simulation core (issue 15; no ROS, the ground truth as the
estimate, lockstep by construction).

    scripts/nabi dev python src/nabi_control/benchmarks/probe_walk_turn.py [--rate 0.1]
        [--angle 90] [--vx 0] [--seeds 0,1,2,3,4] [--walk '{"max_turn_foot_torque_nm": 10}']

Stands up, enters the walk and commands cmd_vel (--vx, --rate) for the time --angle degrees take
at --rate, then zero until the walk stands again (or 15 s). Prints one JSON line per seed: the
true yaw turned from the command's start to the end, steps, the largest roll and pitch, the
base's displacement, whether it fell and the phase it ended in (docs/BENCHMARKS.md, "Walking
turns"). --walk overrides VcosConfig fields (JSON).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from nabi_control.core.config import GaitControllerConfig  # noqa: E402
from walking_runs import walk_and_turn  # noqa: E402


def run(seed: int, vx: float, rate: float, angle_deg: float, walk: dict) -> dict:
    cfg = GaitControllerConfig()
    cfg = dataclasses.replace(cfg, walk=dataclasses.replace(cfg.walk, **walk))
    seconds = math.radians(angle_deg) / abs(rate) if rate else 10.0
    cl, n0, steps = walk_and_turn(vx, rate, seconds, config=cfg, seed=seed, settle_s=15.0)
    yaw = np.unwrap(np.asarray(cl.trace.yaw[n0:]))
    st = cl.ctrl.state()
    return {"seed": seed, "vx_m_s": vx, "rate_rad_s": rate, "cmd_deg": math.copysign(angle_deg, rate),
            "turned_deg": math.degrees(yaw[-1] - yaw[0]), "steps": steps,
            "fell": cl.ctrl.gait == "passive", "fault": st.fault_reason, "phase": st.phase,
            "max_abs_roll_rad": float(np.max(np.abs(cl.trace.roll[n0:]))),
            "max_abs_pitch_rad": float(np.max(np.abs(cl.trace.pitch[n0:]))),
            "dx_m": cl.trace.x[-1] - cl.trace.x[n0], "dy_m": cl.trace.y[-1] - cl.trace.y[n0],
            "sim_s": cl.trace.t[-1] - cl.trace.t[n0]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=0.1, help="cmd_vel.angular.z [rad/s]")
    parser.add_argument("--angle", type=float, default=90.0, help="degrees the command lasts for")
    parser.add_argument("--vx", type=float, default=0.0, help="cmd_vel.linear.x [m/s]")
    parser.add_argument("--seeds", default="0", help="comma-separated")
    parser.add_argument("--walk", default="{}", help="VcosConfig overrides, JSON")
    args = parser.parse_args(argv)
    for seed in (int(s) for s in args.seeds.split(",")):
        print(json.dumps(run(seed, args.vx, args.rate, args.angle, json.loads(args.walk))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
