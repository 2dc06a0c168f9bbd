"""Write the parameter files and their table from the nodes' declarations (issue 18 item 1).

Every node a start script runs declares its parameters from one table (its PARAMS,
nabi_ros.parameters: default, description with the unit, range or choices); the gait controller
and the estimator also declare their whole configuration (nabi_control.core.config's gait
configuration, nabi_estimation.core.ekf's EkfConfig under ekf.*), each field with its
description, unit, range and whether it is tunable (nabi_model.config_schema). From those
declarations this writes

* each node's YAML, every parameter it declares with its value, in the variant(s) the node runs
  in (NODES): the simulated robot's (src/nabi_bringup/config/, what `scripts/nabi sim` passes)
  and the real robot's (src/nabi_bringup/config/robot/, what `scripts/nabi robot` and
  `scripts/nabi hil` pass); a variant's values are the declarations' defaults but for the few
  in VARIANTS;
* docs/PARAMETERS.md, the table of every parameter of every node.

    scripts/nabi dev python scripts/nabi_parameters.py          # write the files
    scripts/nabi dev python scripts/nabi_parameters.py --check  # exit 1 naming each stale one

test/test_parameter_files.py runs the check, so a default changed in the code and not here
fails the tests. To run the robot on other values, change them in a copy of the directory
(`--config-dir`), `--param NODE:NAME:=VALUE`, or `ros2 param set` for the tunable ones.
"""
from __future__ import annotations

import argparse
import math
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "src" / "nabi_bringup" / "config"
DOC = ROOT / "docs" / "PARAMETERS.md"

VARIANTS = {
    # variant: (directory, {node: {parameter: value where it is not the default}})
    "sim": (CONFIG, {
        # the simulator is the clock of the simulated graph; the estimator takes its time from
        # the IMU's stamps. The simulated robot stands up by itself once the graph is up (the
        # controller still starts passive); `--gait NAME` then enters NAME once standing
        "gait_controller": {"use_sim_time": True, "auto_stand": True},
        # the controller's stand-in, on the simulated clock as the controller is (it stamps
        # each command with the state's stamp, not its clock's)
        "hold_peer": {"use_sim_time": True},
        # the filters' noise figures are the simulator's own (its IMU, its exact kinematics), so
        # that the covariance on odom is honest against sim/ground_truth
        "estimator": {"use_sim_time": False, "noise_model": "simulator"},
        # `scripts/nabi sim --clock lockstep` runs at real time at most, so that a person can
        # watch it (and drive it with teleop); the node's default, 0 (as fast as the graph
        # allows), is what tests and benchmarks that start the node themselves get
        "sim": {"max_real_time_factor": 1.0},
    }),
    "robot": (CONFIG / "robot", {
        "gait_controller": {"use_sim_time": False},
        "estimator": {"use_sim_time": False, "noise_model": "robot"},
    }),
}
OTHER_VALUES = {
    # variant: how a run of its graph takes other values than its files'
    "sim": "a copy of this directory (scripts/nabi sim --config-dir), --param NODE:NAME:=VALUE",
    "robot": "a copy of this directory (scripts/nabi robot --config-dir; scripts/nabi hil reads "
             "this one)",
}
SIM, ROBOT_AND_HIL = "`scripts/nabi sim`", "`scripts/nabi robot` and `scripts/nabi hil`"
NODES = {
    # node (its YAML file's name): (what runs it, {variant: the start scripts that pass that YAML},
    # what the start scripts set over the file, '' for nothing)
    "gait_controller": ("nabi_control's gait_controller", {"sim": SIM, "robot": ROBOT_AND_HIL},
                        "--gait (scripts/nabi sim) sets initial_gait, and the robot's graph "
                        "joint_state_rate_hz to the bus rate"),
    "estimator": ("nabi_estimation's estimator_node", {"sim": SIM, "robot": ROBOT_AND_HIL},
                  "--estimator (scripts/nabi sim) sets estimator"),
    "sim": ("nabi_sim's sim_node", {"sim": SIM},
            "--seed, --clock, --headless/--viewer, --duration, --video and --record set seed, "
            "clock_mode, headless and viewer, duration_s, render_path and start_recorded_topics"),
    "hold_peer": ("nabi_sim's hold_peer", {"sim": "`scripts/nabi sim --controller hold_peer`"}, ""),
    "bear_manager": ("nabi_hw's bear_manager", {"robot": ROBOT_AND_HIL},
                     "one process per limb chain (bear_front, bear_back), each given its chain "
                     "and config_file (the hardware YAML)"),
    "imu_manager": ("nabi_hw's imu_manager", {"robot": ROBOT_AND_HIL},
                    "config_file (the hardware YAML)"),
    "hil_world": ("nabi_sim's hil_world", {"robot": "`scripts/nabi hil --world ros`"},
                  "hardware_config (the hardware YAML with the world's ports), seed, faults, "
                  "force_gain_unit, report_file and truth_file from its options"),
    "recorder": ("nabi_bringup's recorder", {
        "sim": "`scripts/nabi sim --record DIR` and `scripts/nabi record DIR`",
        "robot": "`scripts/nabi hil --record DIR`"},
        "output_dir (DIR), await_simulator_end (the start scripts), topics and duration_s "
        "(scripts/nabi record --topics, --duration)"),
    # started by `scripts/nabi teleop` on the operator's terminal with its options: no YAML
    "teleop": ("nabi_bringup's teleop", {}, "`scripts/nabi teleop`'s --rate-hz, --max-linear, "
               "--max-angular and --stamped set rate_hz, max_linear_m_s, max_angular_rad_s and stamped"),
}
WITHOUT_PARAMETERS = {
    # node: why it has none (in a start script's own process: no YAML, no ROS arguments)
    "nabi_supervisor": "the start scripts' own node (nabi_bringup.graph_alarm): on a node's death "
                       "it publishes the ERROR on diagnostics and damping commands",
    "nabi_hil_operator": "`scripts/nabi hil`'s operator (nabi_bringup.hil_operator): arms the "
                         "chains and enters the gaits through their services",
}


def declared(node: str, values: dict) -> dict:
    """The declaration table of `node` (its PARAMS; the estimator's ekf.* those of the variant's
    noise_model, as the node declares them)."""
    import importlib

    from nabi_ros.parameters import config_parameters
    if node == "estimator":
        from nabi_estimation.core.ekf import noise_model
        from nabi_estimation.estimator_node import EstimatorNode
        return {**EstimatorNode.NODE_PARAMS,
                **config_parameters(noise_model(values.get("noise_model", "robot")), "ekf.")}
    module, cls = {"gait_controller": ("nabi_control.gait_controller_node", "GaitControllerNode"),
                   "sim": ("nabi_sim.sim_node", "SimNode"),
                   "hold_peer": ("nabi_sim.tools.hold_peer", "HoldPeer"),
                   "bear_manager": ("nabi_hw.nodes.bear_manager", "BearManager"),
                   "imu_manager": ("nabi_hw.nodes.imu_manager", "ImuManager"),
                   "hil_world": ("nabi_sim.hil_world_node", "HilWorldNode"),
                   "recorder": ("nabi_bringup.recorder", "Recorder"),
                   "teleop": ("nabi_bringup.teleop", "TeleopNode")}[node]
    return getattr(importlib.import_module(module), cls).PARAMS


def table(node: str, variant: str | None) -> dict:
    """{name: Spec} of `node` in `variant` (None: the declarations' defaults): its declarations
    with the variant's values as defaults, use_sim_time first."""
    from nabi_ros.parameters import Spec, spec
    values = VARIANTS[variant][1].get(node, {}) if variant else {}
    out = {"use_sim_time": Spec(False, "rclpy's own: the node's clock follows /clock")}
    out.update({name: spec(entry) for name, entry in declared(node, values).items()})
    for name, value in values.items():
        out[name] = out[name]._replace(default=value)
    return out


def tables(variant: str) -> dict:
    """{node: {name: Spec}} of every node that runs in `variant`."""
    return {node: table(node, variant) for node, (_, variants, _) in NODES.items() if variant in variants}


def yaml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value)
        if "e" in text and "." not in text.split("e")[0]:  # 1e-06 is a string to YAML 1.1
            mantissa, exponent = text.split("e")
            text = f"{mantissa}.0e{exponent}"
        return text
    if isinstance(value, list):
        return "[" + ", ".join(yaml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"' if value == "" or not value.replace("_", "").replace(",", "").isalnum() else value
    return str(value)


def bounds_text(s) -> str:
    from nabi_ros.parameters import _is_range
    if _is_range(s.bounds):
        return "[" + ", ".join(str(b) if isinstance(b, int) else f"{b:g}" for b in s.bounds) + "]"
    if s.bounds is not None:
        return "one of " + ", ".join(f"'{b}'" if b else "''" for b in s.bounds)
    return ""


def node_yaml(node: str, variant: str, table: dict) -> str:
    label, variants, set_over = NODES[node]
    values = VARIANTS[variant][1].get(node, {})
    others = [f"{'robot/' if other == 'robot' else '../'}{node}.yaml ({other})"
              for other in variants if other != variant]
    tunable = any(s.tunable for s in table.values())
    header = (
        f"Parameters of {label} in {variants[variant]}: every parameter the node declares, with its "
        f"default but where this variant ({variant}) sets it: {', '.join(values) or 'nothing'}. "
        "GENERATED by scripts/nabi_parameters.py from the node's declarations (descriptions, units "
        "and ranges are its PARAMS table's); do not edit: change a default in the code or VARIANTS "
        "there and run it again (test/test_parameter_files.py checks). "
        + (f"Other variant: {', '.join(others)}. " if others else "")
        + f"Table: docs/PARAMETERS.md. A run on other values: {OTHER_VALUES[variant]}"
        + (", or, for those marked tunable, ros2 param set while the node runs." if tunable else ".")
        + (f" Set over this file by the start scripts: {set_over}." if set_over else ""))
    lines = [f"# {line}" for line in textwrap.wrap(header, 94)]
    if node == "estimator":
        lines += ["# noise_model names the ekf.* defaults of a node started without such a file: the ekf.*",
                  "# values below are what the filter uses (they are noise_model's here)."]
    lines += ["/**:", "  ros__parameters:"]
    open_groups: list[str] = []
    for name, s in table.items():
        *groups, key = name.split(".")
        common = 0
        while common < min(len(groups), len(open_groups)) and groups[common] == open_groups[common]:
            common += 1
        for depth in range(common, len(groups)):
            lines.append("    " + "  " * depth + f"{groups[depth]}:")
        open_groups = groups
        indent = "    " + "  " * len(groups)
        notes = [n for n in (bounds_text(s), "tunable" if s.tunable else "",
                             f"{variant} variant" if key in values and not groups else "") if n]
        lines.append(f"{indent}# {' '.join(s.description.split())}" + (f" ({'; '.join(notes)})" if notes else ""))
        lines.append(f"{indent}{key}: {yaml_value(s.default)}")
    return "\n".join(lines) + "\n"


def markdown() -> str:
    from nabi_ros.parameters import type_name
    lines = ["# Parameters", "",
             "GENERATED by `scripts/nabi_parameters.py` from the nodes' declarations (each node's PARAMS",
             "table; the gait controller's and the estimator's configuration dataclasses' fields:",
             "`nabi_control/core/config.py` and the modules it re-exports, `nabi_control/core/walk_config.py`,",
             "`nabi_estimation/core/ekf_config.py`); `test/test_parameter_files.py` checks that it is current.",
             "", "Every parameter of every node the start scripts run. *tunable*: settable while the",
             "node runs (`ros2 param set /gait_controller pronk.kp_pitch_n_per_rad 700.0`; the node checks",
             "the value, refuses it with the reason if it does not fit, and its loop takes it between two",
             "ticks; its log and diagnostics say what changed); the others are read-only and refused so.",
             "The shipped YAML holds each one, in the variants the node runs in:",
             "`src/nabi_bringup/config/NODE.yaml` (the simulated robot: `scripts/nabi sim`) and",
             "`src/nabi_bringup/config/robot/NODE.yaml` (the robot: `scripts/nabi robot`, `scripts/nabi",
             "hil`); *default* is the first variant's, and the other's where it differs. A parameter a",
             "node does not declare (a misspelt key in its YAML or on the command line) stops the node at",
             "start with one line naming it.", ""]
    for node, (label, variants, set_over) in NODES.items():
        first, *rest = list(variants) or [None]
        shown = table(node, first)
        others = {other: table(node, other) for other in rest}
        files = "; ".join(f"`{VARIANTS[v][0].relative_to(ROOT)}/{node}.yaml` ({runner})"
                          for v, runner in variants.items())
        said = (f"{label}: {files}. Set over the file by the start scripts: {set_over}." if variants
                else f"{label}: no YAML file; {set_over}.")
        lines += [f"## {node}", "", said, "",
                  "| parameter | type | default | range or choices | tunable | description |",
                  "|---|---|---|---|---|---|"]
        for name, s in shown.items():
            default = f"`{yaml_value(s.default)}`"
            for other, other_table in others.items():
                if other_table[name].default != s.default:
                    default += f" ({other}: `{yaml_value(other_table[name].default)}`)"
            bounds = bounds_text(s).replace("|", "\\|")
            lines.append(f"| `{name}` | {type_name(s)} | {default} | {bounds} | "
                         f"{'yes' if s.tunable else ''} | {' '.join(s.description.split())} |")
        lines.append("")
    lines += ["## Nodes without parameters of their own", "",
              "They run inside a start script's process, take no YAML and no ROS arguments, and declare",
              "only rclpy's own:", ""]
    lines += [f"- `{node}`: {why}." for node, why in WITHOUT_PARAMETERS.items()]
    return "\n".join(lines) + "\n"


def outputs() -> dict[Path, str]:
    """Every file this script writes, with its content."""
    out = {DOC: markdown()}
    for variant, (directory, _) in VARIANTS.items():
        for node, node_table in tables(variant).items():
            out[directory / f"{node}.yaml"] = node_yaml(node, variant, node_table)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 naming each stale file")
    args = ap.parse_args(argv)
    stale = []
    for path, text in outputs().items():
        if path.exists() and path.read_text() == text:
            continue
        shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
        if args.check:
            stale.append(str(shown))
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {shown}")
    if stale:
        print(f"stale (run scripts/nabi dev python scripts/nabi_parameters.py): {', '.join(stale)}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
