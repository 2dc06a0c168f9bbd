"""`scripts/nabi sim`: the NABi-2 node graph on the MuJoCo simulation.

Starts the nodes of the graph that exist in this workspace and says plainly which do not yet:
the simulator, the estimator, the gait controller (or, with `--controller hold_peer`, nabi_sim's
hold_peer, which holds the stand pose), and with `--record DIR` the recorder. Each node runs as
its own process with its parameters from `config/<node>.yaml` (the `/**:` wildcard key, then
`ros__parameters`), overridden by the options below.

The simulator is the clock: with --duration it stops after that much simulated time and the
graph shuts down with status 0. If any node dies, the script names it, tells the graph (an ERROR
on `diagnostics`, damping commands on `joint_commands`), stops the rest and exits non-zero.
Ctrl-C stops everything cleanly (see `supervisor`).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

from nabi_model.names import GAIT_NAMES
from nabi_model.realtime import CPU_IDLE_CHOICES, with_cpu_idle

from nabi_bringup.start_common import graph_stopped, install_dir, start_all, stop_on_signals
from nabi_bringup.supervisor import (EXIT_CONFIGURATION, STAGE_COMMAND, STAGE_OBSERVER, STAGE_ROBOT,
                                     NodeSpec, Supervisor)

CONTROLLERS = ("gait_controller", "hold_peer")

# The real-time treatment of each node (NABI_RT, nabi_model.realtime), applied with
# --scheduling rt (the default). Chosen from measurements (docs/BENCHMARKS.md, Real time):
# - the 1 kHz path -- the simulator standing in for the bus managers, the gait controller -- at
#   SCHED_FIFO, each on a core of its own, so neither waits for the other nor for anything else;
# - the estimator (400 Hz, it may lag: the controller takes the newest estimate) at normal
#   scheduling with a high weight: at SCHED_FIFO beside the simulator the RT tasks of that core
#   passed the kernel's 95 % real-time budget and the whole core was throttled for 50 ms of every
#   second (sched_rt_runtime_us), which dropped the robot;
# - the middleware threads of the estimator and of the recorder at a low SCHED_FIFO priority, so
#   that their transport is drained at once whatever else runs (a reader starved by CPU hogs is
#   one the 1 kHz publishers keep re-sending to); the estimator's Python threads at normal
#   scheduling; the recorder's consumer (the executor's thread, which only queues the bytes) at
#   its middleware's priority and its bag writer at normal: with the consumer at normal the
#   middleware threads above it starved it, the DDS reader histories filled, and the recorder's
#   event thread then spent 60 % of a core scanning them on every heartbeat (Fast DDS
#   History::get_change_nts under perform_heartbeat_response), which dropped the robot in 3 of
#   4 recorded wall-clock pronking runs (docs/BENCHMARKS.md, session 11);
# - no locked memory: mlockall(MCL_FUTURE) made the first use of every new mapping fault the
#   whole of it in, and a controller tick took 50 ms once.
# - idle CPUs that poll instead of halting while the 1 kHz loops live (cpu_latency_us=0, the
#   power-management QoS request cyclictest holds): a halted vCPU of these virtual machines
#   waits for its host to run it again; the controller's overruns fell from 0.14-0.16 % to
#   0.03-0.06 % and publish-to-callback p50 from 0.13 to 0.06-0.08 ms (session 21). Held by
#   the loops, so that `ros2 run` of one of them has it too; it costs an idle core's sleep.
# Nothing spins: every loop sleeps until its next deadline or input.
REALTIME = {"sim": "fifo:80 cpus=1 cpu_latency_us=0", "gait_controller": "fifo:70 cpus=0 cpu_latency_us=0",
            "hold_peer": "fifo:70 cpus=0 cpu_latency_us=0", "estimator": "fifo:20 python=other nice=-10",
            "recorder": "fifo:10"}


def default_config_dir() -> Path:
    """config/ beside the sources when running from src/ (scripts/nabi dev), else the installed one."""
    source = Path(__file__).resolve().parents[1] / "config"
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        return Path(get_package_share_directory("nabi_bringup")) / "config"
    except (ImportError, PackageNotFoundError, LookupError):
        return install_dir() / "share" / "nabi_bringup" / "config"


def config_problems(config_dir: Path, nodes: list[str], shipped_dir: Path | None = None) -> list[str]:
    """What is wrong with the per-node YAML files, before anything starts (one line each):
    config_dir not a directory; a node's ``<node>.yaml`` missing where the shipped directory
    has one (the node would run on its built-in defaults, which differ from the shipped ones:
    no silent fallback); a file that is not YAML or not laid out as ``<node or /**>:
    ros__parameters: {...}``. Unknown keys are refused by each node itself when it starts
    (nabi_ros.parameters.reject_undeclared_overrides, exit 2 before it acts)."""
    import yaml
    if not config_dir.is_dir():
        return [f"--config-dir {config_dir}: not a directory"]
    shipped = shipped_dir if shipped_dir is not None else default_config_dir()
    problems = []
    for name in nodes:
        path = config_dir / f"{name}.yaml"
        if not path.exists():
            if (shipped / f"{name}.yaml").exists():
                problems.append(f"{path}: missing (the shipped {shipped / f'{name}.yaml'} has the "
                                f"{name} parameters; copy it)")
            continue
        try:
            doc = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            first = str(exc).strip().splitlines()
            problems.append(f"{path}: not readable YAML: {' '.join(x.strip() for x in first[:3])}")
            continue
        if not isinstance(doc, dict) or not doc:
            problems.append(f"{path}: must map a node name (or /**) to ros__parameters")
            continue
        for key, value in doc.items():
            params = value.get("ros__parameters") if isinstance(value, dict) else None
            if not isinstance(params, dict):
                problems.append(f"{path}: {key}: must hold a ros__parameters mapping")
    return problems


ESTIMATORS = ("ekf", "invariant_ekf", "kinematic")
"""What estimator_node's `estimator` parameter accepts (the node checks it too)."""


def clock_topic(namespace: str) -> str:
    """The simulated clock of the graph in `namespace`: `/clock` for the default namespace,
    `<namespace>/clock` otherwise -- two namespaced graphs on one domain sharing `/clock` flipped
    each other's time (issue 19 item 5)."""
    return f"{namespace}/clock" if namespace else "/clock"


def clock_remap(namespace: str) -> list[str]:
    """ROS arguments that move a node's `/clock` (the simulator's publisher, every node's time
    source) to the namespace's own clock topic."""
    return ["-r", f"/clock:={clock_topic(namespace)}"] if namespace else []


# With --record, the simulator holds the world until the recorder subscribes to these (the
# per-period streams of the nodes started, relative names): the bag then starts with the run.
RECORDED_FROM_THE_START = {
    "sim": ("joint_states", "imu/data", "sim/ground_truth", "sim/contacts", "actuator_status"),
    "estimator": ("odom", "contacts"),
    "gait_controller": ("joint_commands", "gait/state"),
    "hold_peer": ("joint_commands",),
}


def recorder_topics(config_dir: Path, namespace: str = "") -> set[str] | None:
    """The topics recorder.yaml in config_dir names, as names relative to the graph's namespace
    (a relative name as it is; an absolute one inside the namespace without it; one outside the
    graph, or private, left out), or None when it names none (every topic) or cannot be read
    (config_problems says why). The world is held for these only: held for a topic the recorder
    never takes, it waited start_timeout_s (10 s) and then started with a warning."""
    import yaml
    try:
        doc = yaml.safe_load((config_dir / "recorder.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return None
    names = []
    for value in (doc.values() if isinstance(doc, dict) else ()):
        params = value.get("ros__parameters") if isinstance(value, dict) else None
        if isinstance(params, dict) and isinstance(params.get("topics"), list):
            names += [str(t) for t in params["topics"] if str(t)]
    if not names:
        return None
    prefix = namespace.rstrip("/") + "/"  # ("/" without a namespace)
    return {t[len(prefix):] if t.startswith(prefix) else t for t in names
            if not t.startswith("~") and (not t.startswith("/") or t.startswith(prefix))}


def params_file(config_dir: Path, name: str) -> list[str]:
    """The ROS arguments that give node `name` its YAML in config_dir (`<name>.yaml`), none where
    there is none (a node without a file there has none shipped either: config_problems checks
    that before anything starts)."""
    path = config_dir / f"{name}.yaml"
    return ["--params-file", str(path)] if path.exists() else []


def graph(args: argparse.Namespace, config_dir: Path) -> list[NodeSpec]:
    common = []
    if args.namespace:
        common += ["-r", f"__ns:={args.namespace}", *clock_remap(args.namespace)]
    # on the simulated /clock: the nodes whose own clock decides something (the gait controller's
    # command and estimate timeouts, hold_peer's). The estimator takes its time from the stamps of
    # its inputs and the recorder its receive times from the system clock: neither subscribes to
    # /clock, which each subscriber receives 250 times a second
    use_sim_time = ["-p", "use_sim_time:=true"]
    sim_time = common + use_sim_time

    def params(name: str) -> list[str]:
        return params_file(config_dir, name)

    # command-line options come after the file, so they win
    sim_args = common + params("sim") + ["-p", f"seed:={args.seed}", "-p", f"clock_mode:={args.clock}"]
    if args.headless:
        sim_args += ["-p", "headless:=true", "-p", "viewer:=false"]
    elif args.viewer:
        sim_args += ["-p", "headless:=false", "-p", "viewer:=true"]
    if args.duration is not None:
        sim_args += ["-p", f"duration_s:={args.duration}"]
    est_args = common + params("estimator")
    if args.estimator:
        est_args += ["-p", f"estimator:={args.estimator}"]
    ctrl_args = sim_time + params("gait_controller")
    if args.gait:
        ctrl_args += ["-p", f"initial_gait:={args.gait}"]
    specs = [
        NodeSpec("sim", "nabi_sim", "sim_node", tuple(sim_args), "issue 3 (simulation node)",
                 module="nabi_sim.sim_node", stage=STAGE_ROBOT),
        NodeSpec("estimator", "nabi_estimation", "estimator_node",
                 tuple(est_args), "issue 4 (state estimation)"),
    ]
    if args.controller == "hold_peer":
        specs.append(NodeSpec("hold_peer", "nabi_sim", "hold_peer",
                              tuple(common + params("hold_peer") + use_sim_time), "issue 3 (simulation node)",
                              module="nabi_sim.tools.hold_peer", stage=STAGE_COMMAND))
    else:
        specs.append(NodeSpec("gait_controller", "nabi_control", "gait_controller", tuple(ctrl_args),
                              "issue 5 (gait state machine)", module="nabi_control.gait_controller_node"))
    if args.record:
        chosen = recorder_topics(config_dir, args.namespace)  # (None: every topic)
        topics = [t for spec in specs for t in RECORDED_FROM_THE_START.get(spec.name, ())
                  if chosen is None or t in chosen]
        specs = [dataclasses.replace(spec, ros_args=spec.ros_args + (
            "-p", f"start_recorded_topics:=[{', '.join(topics)}]")) if spec.name == "sim" else spec
                 for spec in specs]
        specs.append(NodeSpec("recorder", "nabi_bringup", "recorder",
                              tuple(common + params("recorder") + ["-p", f"output_dir:={args.record}",
                                                                   "-p", "await_simulator_end:=true"]),
                              "issue 7 (recording)", module="nabi_bringup.recorder",
                              stage=STAGE_OBSERVER, check_exit=True))
    if args.video:
        specs = [dataclasses.replace(spec, ros_args=spec.ros_args + ("-p", f"render_path:={args.video}"))
                 if spec.name == "sim" else spec for spec in specs]
    # --param NODE:NAME:=VALUE last: it wins over the files and the options above
    for node, name, value in args.param:
        specs = [dataclasses.replace(spec, ros_args=spec.ros_args + ("-p", f"{name}:={value}"))
                 if spec.name == node else spec for spec in specs]
    if args.scheduling == "rt":
        specs = [dataclasses.replace(spec, realtime=with_cpu_idle(REALTIME.get(spec.name, ""), args.cpu_idle))
                 for spec in specs]
    return specs


def param_override(text: str) -> tuple[str, str, str]:
    """--param NODE:NAME:=VALUE -> (node, name, value); the node and the name are checked later
    (the node against the graph, the name by the node itself: one it does not declare stops it
    with one line naming it)."""
    node, sep, rest = text.partition(":")
    name, sep2, value = rest.partition(":=")
    if not (sep and sep2 and node and name and value) or not name.replace(".", "_").replace("_", "a").isalnum():
        raise argparse.ArgumentTypeError(f"{text!r} is not NODE:NAME:=VALUE (e.g. gait_controller:auto_stand:=false)")
    return node, name, value


def video_path(parser: argparse.ArgumentParser, text: str) -> str:
    """--video PATH as an absolute path: a .gif or .mp4 file in an existing directory, not there
    yet (parser.error: exit 2)."""
    path = Path(text).expanduser().absolute()
    if path.suffix.lower() not in (".gif", ".mp4"):
        parser.error(f"--video {text}: must end in .gif or .mp4")
    if not path.parent.is_dir():
        parser.error(f"--video {text}: {path.parent} is not a directory")
    if path.exists():
        parser.error(f"--video {text}: exists (a video is never overwritten)")
    return str(path)


def add_cpu_idle_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cpu-idle", choices=CPU_IDLE_CHOICES, default="poll",
                        help="with --scheduling rt: poll (default): while the 1 kHz loops run, "
                             "idle CPUs poll instead of sleeping (a PM QoS CPU-latency request "
                             "of 0 us), so a loop's wake-up does not wait for a CPU to come out "
                             "of a sleep state; deep: they sleep (less power, later wake-ups)")


def namespace_arg(text: str) -> str:
    """'' stays ''; 'a/b' and '/a/b/' become '/a/b' (rcl wants a fully qualified namespace)."""
    stripped = text.strip("/")
    if not stripped:
        return ""
    if not all(part and (part[0].isalpha() or part[0] == "_") and part.replace("_", "a").isalnum()
               for part in stripped.split("/")):
        raise argparse.ArgumentTypeError(f"{text!r} is not a valid ROS namespace")
    return "/" + stripped


def record_dir(parser: argparse.ArgumentParser, text: str) -> str:
    """--record DIR as an absolute path; a directory that exists and is not empty is refused
    (parser.error: exit 2)."""
    record = Path(text).expanduser().absolute()
    if record.exists() and (not record.is_dir() or any(record.iterdir())):
        parser.error(f"--record {text}: exists and is not empty (a bag is never appended to)")
    return str(record)


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="nabi sim", description=__doc__.split("\n\n")[0])
    view = parser.add_mutually_exclusive_group()
    view.add_argument("--headless", action="store_true", help="no viewer window (sim headless:=true)")
    view.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer (sim viewer:=true)")
    parser.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                        help="simulated time to run, then a clean exit with status 0")
    parser.add_argument("--gait", choices=GAIT_NAMES, default=None,
                        help="gait to enter once the robot stands (gait controller initial_gait)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every noise source")
    parser.add_argument("--estimator", choices=ESTIMATORS, default=None,
                        help="the estimator node's filter (its parameter estimator; default: the "
                             "config file's, else the node's default)")
    parser.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                        help="realtime: the simulated robot never waits for the controller, as "
                             "the robot does not (default); lockstep: it steps once each state "
                             "is answered (deterministic for a seed; benchmarks and tests)")
    parser.add_argument("--scheduling", choices=("rt", "normal"), default="rt",
                        help="rt: each node asks the OS for real-time priority, a core and "
                             "locked memory (reported in one line where refused; default); "
                             "normal: ordinary processes")
    add_cpu_idle_arg(parser)
    parser.add_argument("--record", metavar="DIR", default=None,
                        help="record every topic into the rosbag2 bag directory DIR (must not exist)")
    parser.add_argument("--namespace", type=namespace_arg, default="", help="ROS namespace of the whole graph")
    parser.add_argument("--controller", choices=CONTROLLERS, default="gait_controller",
                        help="what commands the joints: the gait controller, or nabi_sim's hold_peer "
                             "(holds the stand pose)")
    parser.add_argument("--config-dir", type=Path, default=None,
                        help="directory of the per-node YAML files (default: nabi_bringup's config/)")
    parser.add_argument("--damping-grace", type=float, default=1.0, metavar="SECONDS",
                        help="when a node dies: how long damping is commanded before the robot "
                             "side is stopped (wall time)")
    parser.add_argument("--video", metavar="PATH", default=None,
                        help="render the run off-screen into PATH (.gif or .mp4, at the simulator's "
                             "render_fps of simulated time), written as the simulator stops")
    parser.add_argument("--param", type=param_override, action="append", default=[],
                        metavar="NODE:NAME:=VALUE",
                        help="one node parameter, over the config files and the options above "
                             "(repeatable; NODE: sim, estimator, gait_controller, hold_peer, "
                             "recorder), e.g. gait_controller:turning_gaits:=walk,pronk")
    args = parser.parse_args(argv)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        parser.error("--duration must be a positive number of seconds")
    if not 0 <= args.seed < 2**31:
        parser.error("--seed must be in [0, 2^31)")
    if not (math.isfinite(args.damping_grace) and 0 <= args.damping_grace <= 60):
        parser.error("--damping-grace must be in [0, 60] seconds")
    if args.record:
        args.record = record_dir(parser, args.record)
    if args.video:
        args.video = video_path(parser, args.video)
    nodes = [spec.name for spec in graph(argparse.Namespace(**{**vars(args), "param": []}),
                                         args.config_dir or default_config_dir())]
    for node, name, _ in args.param:
        if node not in nodes:
            parser.error(f"--param {node}:{name}: {node!r} is not a node of this graph "
                         f"(its nodes: {', '.join(nodes)})")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    config_dir = args.config_dir or default_config_dir()
    alarm = None

    def on_failure(dead_node: str, grace_s: float) -> None:
        if alarm is not None:
            alarm.node_died(dead_node, grace_s, supervisor.returncode(dead_node))

    problems = config_problems(config_dir, [spec.name for spec in graph(args, config_dir)])
    if problems:
        for problem in problems:
            print(f"[nabi] sim: {problem}", file=sys.stderr, flush=True)
        print("[nabi] sim: configuration refused; nothing started", file=sys.stderr, flush=True)
        return EXIT_CONFIGURATION
    supervisor = Supervisor(install_dir(), damping_grace_s=args.damping_grace, on_failure=on_failure)
    present, missing = supervisor.available(graph(args, config_dir))
    for spec in missing:
        print(f"[nabi] not there yet: {spec.name} ({spec.package}/{spec.executable}), "
              f"delivered by {spec.delivered_by}", flush=True)
    if not any(spec.name == "sim" for spec in present):
        print("[nabi] sim: the simulation node does not exist yet, so there is no robot to run; "
              f"nodes present: {', '.join(s.name for s in present) or 'none'}. Nothing started.",
              file=sys.stderr, flush=True)
        return 1
    stop_on_signals(supervisor)
    start_all(supervisor, present)
    try:
        from nabi_bringup.graph_alarm import GraphAlarm
        alarm = GraphAlarm(args.namespace, sim_time=True)
    except Exception as exc:  # noqa: BLE001 - the graph runs without it; say so once
        print(f"[nabi] cannot tell the graph about node deaths (no supervisor node): {exc}",
              file=sys.stderr, flush=True)
    try:
        outcome = supervisor.wait(finishers=("sim",))
    finally:
        if alarm is not None:
            alarm.close()
    return graph_stopped(outcome)


if __name__ == "__main__":
    sys.exit(main())
