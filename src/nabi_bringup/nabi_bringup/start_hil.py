"""`scripts/nabi hil`: the robot's own graph closing its loop through emulated buses.

Starts the hardware-in-the-loop world (nabi_sim's `hil_world`: the MuJoCo robot behind both
BEAR chains and the VN-100, served byte for byte on pseudo-terminals, on the wall clock), waits
until its ports exist, and then starts exactly the processes `scripts/nabi robot` starts --
two bear_manager, imu_manager, estimator, gait controller, with the robot's real-time treatment
-- unchanged, with the shipped hardware configuration whose ports point at the world. Then it
arms the robot as an operator does (`<chain>/enable`, `gait/set stand`, then `--gait`), unless
`--no-arm`. `--record DIR` records everything, the world's `sim/ground_truth` included;
`--fault KIND[:TARGET]@START[+DURATION]` (repeatable; nabi_sim.core.hil_world.FAULT_KINDS)
scripts byte-level faults during the run, measured from the actuators' registers and written
with the world's counters to `--report FILE` (JSON).

After `--duration` seconds of wall time the graph stops in stages with status 0 (the world
last). A node that dies is named, the rest stopped, exit non-zero (see `supervisor`).
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

from nabi_model.names import GAIT_NAMES
from nabi_model.realtime import with_cpu_idle

from nabi_bringup import start_robot, start_sim
from nabi_bringup.start_common import (graph_stopped, install_dir, refuse_missing, start_all,
                                       stop_on_signals)
from nabi_bringup.start_sim import namespace_arg
from nabi_bringup.supervisor import STAGE_OBSERVER, NodeSpec, Supervisor

WORLD_REALTIME = "fifo:85 cpu_latency_us=0"
"""The world stands for the robot's physics and its actuators' MCUs: highest priority, no core
of its own (it sleeps between physics steps; pinning it would take a core from the robot's
processes, which on the robot have both). On this machine it shares the two cores with the
robot's graph, which the robot's own computer would not."""

PORTS_READY_TIMEOUT_S = 60.0


TWO_CORE_BUS_RATE_HZ = 500.0
"""--bus-rate-hz auto on a machine of two cores or fewer: there the world itself takes about a
third of a core that the robot's computer would give to its graph, and with the bus, joint
states and the controller at 1 kHz the estimator (the one node at normal priority) was starved,
lagged seconds and lost IMU samples (docs/BENCHMARKS.md, Hardware in the loop)."""


def bus_rate_hz(option: str | None) -> float | None:
    """The bus and joint-state rate to run at: None = the configuration's."""
    if option in (None, "config"):
        return None
    if option == "auto":
        return TWO_CORE_BUS_RATE_HZ if (os.cpu_count() or 1) <= 2 else None
    return float(option)


def hil_hardware_config(template: Path, port_dir: Path, rate_hz: float | None = None) -> Path:
    """The hardware YAML of `template` with every port moved into `port_dir` (where the world
    makes its ptys appear) and, with `rate_hz`, the bus cycle cap and the joint-state rate set
    to it; nothing else changes. Returns the new file's path."""
    import yaml
    from nabi_hw.config import load_hardware_config
    data = yaml.safe_load(template.read_text())
    for leg, chain in data["chains"].items():
        chain["port"] = str(port_dir / f"bear_{leg}")
    data["imu"]["port"] = str(port_dir / "imu")
    if rate_hz is not None:
        data["bear"]["max_cycle_rate_hz"] = float(rate_hz)
        data["bear"]["publish_rate_hz"] = float(rate_hz)
        for chain in data["chains"].values():
            chain.pop("max_cycle_rate_hz", None)
            chain.pop("publish_rate_hz", None)
    out = port_dir / "hardware.yaml"
    out.write_text(f"# {template} with the ports of the hardware-in-the-loop world\n"
                   + yaml.safe_dump(data, sort_keys=False))
    load_hardware_config(out)  # validated as the managers will
    return out


def robot_params_file(name: str) -> list[str]:
    """The ROS arguments that give node `name` its YAML in the robot's directory, beside the
    managers', the estimator's and the controller's (start_robot.default_config_dir())."""
    return start_sim.params_file(start_robot.default_config_dir(), name)


def world_spec(args: argparse.Namespace, config_file: Path, report: Path | None) -> NodeSpec:
    """The world: `--world plain` (default) is nabi_sim.core.hil_world's own process, with no
    middleware at all (the ground truth goes to --truth; 39 % of a core against the node's 55 %
    serving one chain at 1 kHz); `--world ros` is the hil_world node, which also publishes
    sim/ground_truth, sim/contacts and diagnostics."""
    realtime = with_cpu_idle(WORLD_REALTIME, args.cpu_idle) if args.world_scheduling == "rt" else ""
    truth = str(Path(args.truth).absolute()) if args.truth else ""
    if args.world == "plain":
        plain = ["--hardware-config", str(config_file), "--seed", str(args.seed)]
        plain += ["--force-gain-unit", args.force_gain_unit] if args.force_gain_unit else []
        for f in args.fault:
            plain += ["--fault", f]
        plain += ["--truth", truth] if truth else []
        plain += ["--report", str(report)] if report is not None else []
        return NodeSpec("world", "nabi_sim", "hil_world_plain", (), "issue 13 (HIL)",
                        module="nabi_sim.core.hil_world", stage=STAGE_OBSERVER, realtime=realtime,
                        args=tuple(plain), check_exit=True)
    ros_args = ["-r", f"__ns:={args.namespace}"] if args.namespace else []
    ros_args += robot_params_file("hil_world")
    ros_args += ["-p", f"hardware_config:={config_file}", "-p", f"seed:={args.seed}"]
    if args.force_gain_unit:
        ros_args += ["-p", f"force_gain_unit:={args.force_gain_unit}"]
    if args.fault:
        ros_args += ["-p", "faults:=[" + ",".join(f"'{f}'" for f in args.fault) + "]"]
    if report is not None:
        ros_args += ["-p", f"report_file:={report}"]
    if truth:
        ros_args += ["-p", f"truth_file:={truth}"]
    return NodeSpec("world", "nabi_sim", "hil_world", tuple(ros_args), "issue 13 (HIL)",
                    module="nabi_sim.hil_world_node", stage=STAGE_OBSERVER, realtime=realtime,
                    check_exit=True)


def recorder_spec(args: argparse.Namespace) -> NodeSpec:
    ros_args = (["-r", f"__ns:={args.namespace}"] if args.namespace else []) + robot_params_file(
        "recorder") + ["-p", f"output_dir:={args.record}"]
    return NodeSpec("recorder", "nabi_bringup", "recorder", tuple(ros_args), "issue 7 (recording)",
                    module="nabi_bringup.recorder", stage=STAGE_OBSERVER, check_exit=True,
                    realtime=start_sim.REALTIME["recorder"] if args.scheduling == "rt" else "")


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="nabi hil", description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                        help="wall time to run, then a clean exit with status 0")
    parser.add_argument("--gait", choices=GAIT_NAMES, default=None,
                        help="gait the operator enters once the robot balances")
    parser.add_argument("--seed", type=int, default=0, help="seed of every noise source")
    parser.add_argument("--record", metavar="DIR", default=None,
                        help="record every topic into the rosbag2 bag directory DIR (must not exist)")
    parser.add_argument("--fault", action="append", default=[], metavar="KIND[:TARGET]@START[+DUR]",
                        help="a byte-level fault at START s of world time for DUR s, e.g. "
                             "silent:front/2@12+1, stray:back@10+5, corrupt:front@10+0.2, "
                             "unplug:back@12+2, imu_unplug@10+1, imu_crc@10+0.5 (repeatable)")
    parser.add_argument("--report", metavar="FILE", default=None,
                        help="write the world's fault records and counters here (JSON)")
    parser.add_argument("--truth", metavar="FILE.npz", default=None,
                        help="write the base's true state every 2 ms here (the world logs it "
                             "in-process: no middleware load; what the benchmarks measure)")
    parser.add_argument("--config", metavar="YAML", default=None,
                        help="hardware configuration to run (default: nabi_hw/config/hardware.yaml);"
                             " its ports are replaced by the world's")
    parser.add_argument("--bus-rate-hz", default="auto", metavar="HZ|auto|config",
                        help="bus cycles and joint states per second; auto (default): "
                             f"{TWO_CORE_BUS_RATE_HZ:.0f} on a machine of two cores or fewer "
                             "(where the world takes a third of a core the robot would have), "
                             "else the configuration's")
    parser.add_argument("--force-gain-unit", choices=("a_per_rad", "nm_per_rad"), default=None,
                        help="how the emulated BEARs read the direct-force gains (the robot's "
                             "truth; default: what the configuration says, which may be wrong)")
    parser.add_argument("--scheduling", choices=("rt", "normal"), default="rt",
                        help="rt: the robot's real-time treatment (start_robot.REALTIME) and the "
                             "world at SCHED_FIFO; normal: ordinary processes")
    start_sim.add_cpu_idle_arg(parser)
    parser.add_argument("--world", choices=("plain", "ros"), default="plain",
                        help="plain: the world process has no middleware (default; about 15 %% "
                             "of a core less than the node); ros: it also publishes "
                             "sim/ground_truth, sim/contacts and diagnostics")
    parser.add_argument("--world-scheduling", choices=("rt", "normal"), default="rt",
                        help="the world's own treatment (default rt: SCHED_FIFO 85, whatever "
                             "--scheduling gives the robot's processes)")
    parser.add_argument("--namespace", type=namespace_arg, default="", help="ROS namespace of the whole graph")
    parser.add_argument("--no-arm", action="store_true",
                        help="leave arming (<chain>/enable, gait/set) to the user")
    args = parser.parse_args(argv)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        parser.error("--duration must be a positive number of seconds")
    if not 0 <= args.seed < 2**31:
        parser.error("--seed must be in [0, 2^31)")
    try:
        rate = bus_rate_hz(args.bus_rate_hz)
    except ValueError:
        parser.error(f"--bus-rate-hz {args.bus_rate_hz!r}: a number of Hz, auto or config")
    if rate is not None and not (math.isfinite(rate) and 10.0 <= rate <= 10_000.0):
        parser.error("--bus-rate-hz must be in [10, 10000] Hz")
    args.bus_rate = rate
    from nabi_model.errors import ConfigError
    from nabi_sim.core.hil_world import FaultEvent
    for text in args.fault:
        try:
            FaultEvent.parse(text, ("front", "back"))
        except ConfigError as exc:
            parser.error(f"--fault: {exc}")
    if args.record:
        args.record = start_sim.record_dir(parser, args.record)
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from nabi_hw.config import default_config_path
    from nabi_model.errors import ConfigError
    template = Path(args.config).resolve() if args.config else default_config_path()
    port_dir = Path(tempfile.mkdtemp(prefix="nabi-hil-"))
    try:
        try:
            config_file = hil_hardware_config(template, port_dir, args.bus_rate)
        except (ConfigError, OSError, KeyError, TypeError) as exc:
            print(f"[nabi] hil: bad hardware configuration {template}: {exc}; nothing started",
                  file=sys.stderr, flush=True)
            return 2
        if args.bus_rate is not None:
            print(f"[nabi] hil: bus and joint states at {args.bus_rate:.0f} Hz "
                  f"(--bus-rate-hz {args.bus_rate_hz}; {os.cpu_count()} CPUs)", flush=True)
        return _run(args, config_file, port_dir)
    finally:
        shutil.rmtree(port_dir, ignore_errors=True)


def _run(args: argparse.Namespace, config_file: Path, port_dir: Path) -> int:
    from nabi_hw.config import load_hardware_config
    supervisor = Supervisor(install_dir())
    report = Path(args.report).absolute() if args.report else None
    world = world_spec(args, config_file, report)
    robot = start_robot.graph(config_file, args.namespace, args.scheduling, args.cpu_idle)
    specs = [world, *robot] + ([recorder_spec(args)] if args.record else [])
    present, missing = supervisor.available(specs)
    if refuse_missing("hil", missing):
        return 1
    stop_on_signals(supervisor)
    supervisor.start(world)
    # --duration ends the run from here, not in the world: the graph then stops in stages --
    # controller and estimator, the managers (damping their chains), and the world last, so
    # that no manager sees its bus vanish under it
    timer = None
    if args.duration is not None:
        timer = threading.Timer(args.duration, supervisor.request_stop)
        timer.daemon = True
        timer.start()
    ports = list(load_hardware_config(config_file).ports().values())
    deadline = time.monotonic() + PORTS_READY_TIMEOUT_S
    while not all(os.path.exists(p) for p in ports):
        if supervisor.returncode("world") is not None or time.monotonic() > deadline \
                or supervisor.stop_requested:
            supervisor.request_stop()
            outcome = supervisor.wait(finishers=("world",))
            print(f"[nabi] hil: the world did not bring up its ports "
                  f"({', '.join(p for p in ports if not os.path.exists(p))}): {outcome.reason}",
                  file=sys.stderr, flush=True)
            return outcome.exit_code or 1
        time.sleep(0.05)
    start_all(supervisor, specs[1:])
    operator = None
    if not args.no_arm:
        from nabi_bringup.hil_operator import HilOperator
        operator = HilOperator(args.namespace, args.gait).start()
    try:
        outcome = supervisor.wait()
    finally:
        if timer is not None:
            timer.cancel()
        if operator is not None:
            operator.close()
    return graph_stopped(outcome)


if __name__ == "__main__":
    sys.exit(main())
