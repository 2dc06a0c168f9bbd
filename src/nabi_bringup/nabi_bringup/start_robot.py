"""`scripts/nabi robot`: the NABi-2 node graph on the real robot (the hardware part).

Before anything starts, the hardware configuration (nabi_hw/config/hardware.yaml, or --config)
is validated and every serial port it names -- the two BEAR limb chains and the VN-100 -- is
checked: a missing or inaccessible port fails fast with one line naming it and exit status 2,
and nothing is started or commanded. With every port present it starts one bear_manager per
limb chain, the imu_manager, the estimator and the gait controller under the Supervisor, each
with its robot YAML (nabi_bringup/config/robot/, or --config-dir: every parameter the node
declares, the robot's values; scripts/nabi_parameters.py writes them), the managers also with
the hardware configuration's path. The chains start passive (BEAR damping) until
`<chain>/enable`; if any node dies, the script names it, stops the rest (each manager damps its
actuators on the way out) and exits non-zero.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

from nabi_model.errors import ConfigError
from nabi_model.names import LEG_NAMES
from nabi_model.realtime import with_cpu_idle

from nabi_bringup import start_sim
from nabi_bringup.start_common import (graph_stopped, install_dir, refuse_missing, start_all,
                                       stop_on_signals)
from nabi_bringup.supervisor import STAGE_COMMAND, STAGE_ROBOT, NodeSpec, Supervisor

def _spec(name: str, executable: str, module: str, ros_args: list[str]) -> NodeSpec:
    """A hardware-manager NodeSpec: runnable from src/ without a build (``module``) and stopped
    with the robot side of the graph."""
    return NodeSpec(name, "nabi_hw", executable, tuple(ros_args), "issue 8 (hardware managers)",
                    module=module, stage=STAGE_ROBOT)


def check_ports(ports: dict[str, str]) -> list[str]:
    """One problem per port that does not exist or cannot be read and written."""
    problems = []
    for what, port in ports.items():
        if not os.path.exists(port):
            problems.append(f"{what} port {port} does not exist")
        elif not os.access(port, os.R_OK | os.W_OK):
            problems.append(f"{what} port {port} is not readable and writable by this user")
    return problems


# The real-time treatment of the robot's processes (NABI_RT, nabi_model.realtime; --scheduling
# rt, the default), on the lines measured in simulation (start_sim.REALTIME): each limb chain's
# bus loop at SCHED_FIFO on a core of its own (the dissertation's per-chain processes), the IMU
# and the controller below them, the estimator at a high normal weight. The kernel's real-time
# budget is per core (95 %): a bus loop that never sleeps would be throttled for 50 ms of every
# second. The shipped loop blocks on every reply (max_cycle_rate_hz 0: as fast as the bus
# answers); whether that leaves enough idle time on the robot's wire is for the
# hardware-in-the-loop issue to measure (set max_cycle_rate_hz if it does not).
# The loops hold the CPUs out of deep idle states (cpu_latency_us=0, start_sim.REALTIME): on the
# robot's i5 a deep C-state's exit costs tens to hundreds of microseconds of every wake-up.
REALTIME = {"bear_front": "fifo:80 cpus=0 cpu_latency_us=0", "bear_back": "fifo:80 cpus=1 cpu_latency_us=0",
            "imu": "fifo:75 cpus=1", "gait_controller": "fifo:70 cpus=0 cpu_latency_us=0",
            "estimator": "fifo:20 python=other nice=-10"}


YAML_FILES = ("bear_manager", "imu_manager", "estimator", "gait_controller")
"""The per-node YAML files of the robot's graph (both bus managers read bear_manager.yaml)."""


def default_config_dir() -> Path:
    """The robot's per-node YAML (YAML_FILES): robot/ in nabi_bringup's config directory."""
    return start_sim.default_config_dir() / "robot"


def graph(config_file: Path, namespace: str, scheduling: str = "rt", cpu_idle: str = "poll",
          config_dir: Path | None = None) -> list[NodeSpec]:
    common = ["-r", f"__ns:={namespace}"] if namespace else []
    config_dir = default_config_dir() if config_dir is None else config_dir

    def params_file(name: str) -> list[str]:
        return start_sim.params_file(config_dir, name)
    params = ["-p", f"config_file:={config_file}"]
    specs = [_spec(f"bear_{leg}", "bear_manager", "nabi_hw.nodes.bear_manager",
                   common + ["-r", f"__node:=bear_{leg}"] + params_file("bear_manager")
                   + ["-p", f"chain:={leg}"] + params)
             for leg in LEG_NAMES]
    specs.append(_spec("imu", "imu_manager", "nabi_hw.nodes.imu_manager",
                       common + params_file("imu_manager") + params))
    # the same estimator and gait controller as in simulation, on the wall clock
    specs.append(NodeSpec("estimator", "nabi_estimation", "estimator_node", tuple(common + params_file("estimator")),
                          "issue 4 (state estimation)", module="nabi_estimation.estimator_node",
                          stage=STAGE_COMMAND))
    # the controller ticks on each combined joint state: told their rate, its deadline
    # accounting counts a missed state, not a 1 kHz tick the bus never offered
    from nabi_hw.config import load_hardware_config
    hw = load_hardware_config(config_file)
    state_rate_hz = hw.chains[hw.joint_states.merged_by].publish_rate_hz
    controller_args = common + params_file("gait_controller") + ["-p", f"joint_state_rate_hz:={state_rate_hz}"]
    specs.append(NodeSpec("gait_controller", "nabi_control", "gait_controller", tuple(controller_args),
                          "issue 5 (gait state machine)", module="nabi_control.gait_controller_node",
                          stage=STAGE_COMMAND))
    if scheduling == "rt":
        specs = [dataclasses.replace(spec, realtime=with_cpu_idle(REALTIME.get(spec.name, ""), cpu_idle))
                 for spec in specs]
    return specs


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="nabi robot", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", metavar="YAML", default=None,
                        help="hardware configuration (default: nabi_hw/config/hardware.yaml)")
    parser.add_argument("--config-dir", metavar="DIR", type=Path, default=None,
                        help="the per-node YAML of the managers, the estimator and the gait controller (default: "
                             "nabi_bringup/config/robot/)")
    parser.add_argument("--namespace", default="", help="ROS namespace of the whole graph")
    parser.add_argument("--scheduling", choices=("rt", "normal"), default="rt",
                        help="rt: each process asks for real-time priority and a core (reported "
                             "in one line where refused; default); normal: ordinary processes")
    start_sim.add_cpu_idle_arg(parser)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from nabi_hw.config import default_config_path, load_hardware_config
    try:
        config_file = Path(args.config).resolve() if args.config else default_config_path()
        hardware = load_hardware_config(config_file)
    except ConfigError as exc:
        print(f"[nabi] robot: bad hardware configuration: {exc}; nothing started",
              file=sys.stderr, flush=True)
        return 2
    problems = check_ports(hardware.ports())
    if problems:
        print(f"[nabi] robot: {'; '.join(problems)} (config {config_file}); is the hardware "
              f"connected and powered? Nothing started, nothing commanded.",
              file=sys.stderr, flush=True)
        return 2
    supervisor = Supervisor(install_dir())
    config_dir = args.config_dir or default_config_dir()
    problems = start_sim.config_problems(config_dir, list(YAML_FILES), default_config_dir())
    if problems:
        print(f"[nabi] robot: {'; '.join(problems)}; nothing started", file=sys.stderr, flush=True)
        return 2
    present, missing = supervisor.available(graph(config_file, args.namespace, args.scheduling, args.cpu_idle,
                                                  config_dir))
    if refuse_missing("robot", missing):
        return 1
    stop_on_signals(supervisor)
    start_all(supervisor, present)
    return graph_stopped(supervisor.wait())


if __name__ == "__main__":
    sys.exit(main())
