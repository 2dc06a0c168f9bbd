"""`scripts/nabi sim`: the NABi-2 node graph on the MuJoCo simulation.

Starts the nodes of the graph that exist in this workspace and says plainly which do not yet.
The simulator is the clock: with --duration it stops after that much simulated time and the
graph shuts down with status 0. If any node dies, the script names it and exits non-zero.
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from pathlib import Path

from nabi_model.names import GAIT_NAMES

from nabi_bringup.supervisor import NodeSpec, Supervisor


def graph(args: argparse.Namespace, config_dir: Path) -> list[NodeSpec]:
    common = []
    if args.namespace:
        common += ["-r", f"__ns:={args.namespace}"]
    common += ["-p", "use_sim_time:=true"]

    def params(name: str) -> list[str]:
        path = config_dir / f"{name}.yaml"
        return ["--params-file", str(path)] if path.exists() else []

    sim_args = common + params("sim") + ["-p", f"seed:={args.seed}", "-p", f"headless:={str(args.headless).lower()}"]
    if args.duration is not None:
        sim_args += ["-p", f"duration_s:={args.duration}"]
    ctrl_args = common + params("gait_controller")
    if args.gait:
        ctrl_args += ["-p", f"initial_gait:={args.gait}"]
    specs = [
        NodeSpec("sim", "nabi_sim", "sim_node", tuple(sim_args), "issue 3 (simulation node)"),
        NodeSpec("estimator", "nabi_estimation", "estimator_node",
                 tuple(common + params("estimator")), "issue 4 (state estimation)"),
        NodeSpec("gait_controller", "nabi_control", "gait_controller", tuple(ctrl_args),
                 "issue 5 (gait state machine)"),
    ]
    if args.record:
        specs.append(NodeSpec("recorder", "nabi_bringup", "recorder",
                              tuple(common + ["-p", f"output_dir:={args.record}"]),
                              "issue 7 (recording)"))
    return specs


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="nabi sim", description=__doc__.split("\n\n")[0])
    parser.add_argument("--headless", action="store_true", help="no viewer window")
    parser.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                        help="simulated time to run, then a clean exit with status 0")
    parser.add_argument("--gait", choices=GAIT_NAMES, default=None,
                        help="gait to enter once the robot stands")
    parser.add_argument("--seed", type=int, default=0, help="seed of every noise source")
    parser.add_argument("--record", metavar="DIR", default=None, help="record an MCAP bag into DIR")
    parser.add_argument("--namespace", default="", help="ROS namespace of the whole graph")
    args = parser.parse_args(argv)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        parser.error("--duration must be a positive number of seconds")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    install = Path(os.environ.get("NABI_WORKSPACE", ".")) / "install"
    config_dir = install / "share" / "nabi_bringup" / "config"
    supervisor = Supervisor(install)
    present, missing = supervisor.available(graph(args, config_dir))
    for spec in missing:
        print(f"[nabi] not there yet: {spec.name} ({spec.package}/{spec.executable}), "
              f"delivered by {spec.delivered_by}", flush=True)
    if not any(spec.name == "sim" for spec in present):
        print("[nabi] sim: the simulation node does not exist yet, so there is no robot to run; "
              f"nodes present: {', '.join(s.name for s in present) or 'none'}. Nothing started.",
              file=sys.stderr, flush=True)
        return 1
    signal.signal(signal.SIGINT, supervisor.request_stop)
    signal.signal(signal.SIGTERM, supervisor.request_stop)
    for spec in present:
        supervisor.start(spec)
    outcome = supervisor.wait(finishers=("sim",))
    stream = sys.stderr if outcome.exit_code else sys.stdout
    print(f"[nabi] graph stopped: {outcome.reason}", file=stream, flush=True)
    return outcome.exit_code


if __name__ == "__main__":
    sys.exit(main())
