"""Write the parameter files and their table from the nodes' declarations (issue 18 item 1).

The gait controller and the estimator declare, besides their own few parameters, their whole
configuration (nabi_control.core.config's gait configuration, nabi_estimation.core.ekf's
EkfConfig under ekf.*), each field with its description, unit, range and whether it is tunable
(nabi_model.config_schema). From those declarations this writes

* each node's YAML in two variants, every parameter it declares with its value: the simulated
  robot's (src/nabi_bringup/config/, what `scripts/nabi sim` passes) and the real robot's
  (src/nabi_bringup/config/robot/, what `scripts/nabi robot` and `scripts/nabi hil` pass); a
  variant's values are the declarations' defaults but for the few in VARIANTS;
* docs/PARAMETERS.md, the table of every parameter of both nodes.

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
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "src" / "nabi_bringup" / "config"
DOC = ROOT / "docs" / "PARAMETERS.md"

VARIANTS = {
    # variant: (directory, what runs it, {node: {parameter: value where it is not the default}})
    "sim": (CONFIG, "`scripts/nabi sim`", {
        # the simulator is the clock of the simulated graph; the estimator takes its time from
        # the IMU's stamps. The simulated robot stands up by itself once the graph is up (the
        # controller still starts passive); `--gait NAME` then enters NAME once standing
        "gait_controller": {"use_sim_time": True, "auto_stand": True},
        # the filters' noise figures are the simulator's own (its IMU, its exact kinematics), so
        # that the covariance on odom is honest against sim/ground_truth
        "estimator": {"use_sim_time": False, "noise_model": "simulator"},
    }),
    "robot": (CONFIG / "robot", "`scripts/nabi robot` and `scripts/nabi hil`", {
        "gait_controller": {"use_sim_time": False},
        "estimator": {"use_sim_time": False, "noise_model": "robot"},
    }),
}
NODES = {"gait_controller": "nabi_control's gait_controller",
         "estimator": "nabi_estimation's estimator_node"}


def tables(variant: str) -> dict:
    """{node: {name: Spec}} of a variant: each node's declarations with the variant's values as
    defaults (the estimator's ekf.* are its noise model's), use_sim_time first."""
    from nabi_ros.parameters import Spec, config_parameters, spec
    from nabi_control.gait_controller_node import GaitControllerNode
    from nabi_estimation.core.ekf import noise_model
    from nabi_estimation.estimator_node import EstimatorNode
    values = VARIANTS[variant][2]
    out = {}
    for node, declared in (("gait_controller", GaitControllerNode.PARAMS),
                           ("estimator", {**EstimatorNode.NODE_PARAMS, **config_parameters(
                               noise_model(values["estimator"]["noise_model"]), "ekf.")})):
        table = {"use_sim_time": Spec(False, "rclpy's own: the node's clock follows /clock")}
        table.update({name: spec(entry) for name, entry in declared.items()})
        for name, value in values[node].items():
            table[name] = table[name]._replace(default=value)
        out[node] = table
    return out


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
        return f"[{s.bounds[0]:g}, {s.bounds[1]:g}]"
    if s.bounds is not None:
        return "one of " + ", ".join(f"'{b}'" if b else "''" for b in s.bounds)
    return ""


def node_yaml(node: str, variant: str, table: dict) -> str:
    directory, runner, values = VARIANTS[variant]
    other = [v for v in VARIANTS if v != variant][0]
    lines = [
        f"# Parameters of {NODES[node]} in {runner}: every parameter the node declares,",
        f"# with its default but where this variant ({variant}) sets it: "
        + (", ".join(f"{k}" for k in values[node]) or "nothing") + ".",
        f"# GENERATED by scripts/nabi_parameters.py from the node's declarations (descriptions,",
        "# units and ranges are the configuration dataclasses'); do not edit: change a default in",
        "# the code or VARIANTS there and run it again (test/test_parameter_files.py checks). The",
        f"# {other} variant: {'robot/' if other == 'robot' else '../'}{node}.yaml. Table: docs/PARAMETERS.md.",
        "# A run on other values: a copy of this directory (--config-dir), --param NODE:NAME:=VALUE,",
        "# or, for those marked tunable, ros2 param set while the node runs.",
    ]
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
                             f"{variant} variant" if key in values[node] and not groups else "") if n]
        lines.append(f"{indent}# {' '.join(s.description.split())}" + (f" ({'; '.join(notes)})" if notes else ""))
        lines.append(f"{indent}{key}: {yaml_value(s.default)}")
    return "\n".join(lines) + "\n"


def markdown(sim: dict, robot: dict) -> str:
    from nabi_ros.parameters import type_name
    lines = ["# Parameters", "",
             "GENERATED by `scripts/nabi_parameters.py` from the nodes' declarations (the configuration",
             "dataclasses' fields: `nabi_control/core/config.py`, `nabi_control/core/walk_config.py`,",
             "`nabi_estimation/core/ekf.py`); `test/test_parameter_files.py` checks that it is current.",
             "", "Every parameter of the gait controller and the estimator. *tunable*: settable while the",
             "node runs (`ros2 param set /gait_controller pronk.kp_pitch_n_per_rad 700.0`; the node checks",
             "the value, refuses it with the reason if it does not fit, and its loop takes it between two",
             "ticks; its log and diagnostics say what changed); the others are read-only and refused so.",
             "The shipped YAML holds each one: `src/nabi_bringup/config/NODE.yaml` (simulated robot) and",
             "`src/nabi_bringup/config/robot/NODE.yaml` (the robot); *default* is the simulated robot's,",
             "and the robot's where it differs. A parameter a node does not declare (a misspelt key in",
             "its YAML or on the command line) stops the node at start with one line naming it.", ""]
    for node in NODES:
        lines += [f"## {node}", "", "| parameter | type | default | range or choices | tunable | description |",
                  "|---|---|---|---|---|---|"]
        for name, s in sim[node].items():
            default = f"`{yaml_value(s.default)}`"
            r = robot[node][name].default
            if r != s.default:
                default += f" (robot: `{yaml_value(r)}`)"
            bounds = bounds_text(s).replace("|", "\\|")
            lines.append(f"| `{name}` | {type_name(s)} | {default} | {bounds} | "
                         f"{'yes' if s.tunable else ''} | {' '.join(s.description.split())} |")
        lines.append("")
    return "\n".join(lines)


def outputs() -> dict[Path, str]:
    """Every file this script writes, with its content."""
    sim, robot = tables("sim"), tables("robot")
    out = {DOC: markdown(sim, robot)}
    for variant, table in (("sim", sim), ("robot", robot)):
        for node in NODES:
            out[VARIANTS[variant][0] / f"{node}.yaml"] = node_yaml(node, variant, table[node])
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
