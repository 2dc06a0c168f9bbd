"""The shipped parameter files and their table (issue 18 item 1): docs/PARAMETERS.md and the YAML
of every node the start scripts run, in each variant it runs in (src/nabi_bringup/config/ for the
simulated robot, config/robot/ for the robot and the HIL graph), are what
scripts/nabi_parameters.py writes from the nodes' declarations today, and no other YAML is
there; each YAML holds every parameter its node declares and nothing else, declared from it the
node gets the variant's values, and the gait controller and the estimator started on theirs run
on the configuration the code's defaults and the variant's few values make (the YAML parses as
rclpy reads it: nested names, empty lists, exponents)."""
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
from nabi_testing import require

rclpy = require("rclpy")

ROOT = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("nabi_parameters", ROOT / "scripts" / "nabi_parameters.py")
nabi_parameters = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(nabi_parameters)


def test_the_checked_in_files_are_current():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "nabi_parameters.py"), "--check"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr


def test_the_check_finds_a_stale_file(tmp_path, monkeypatch):
    outputs = nabi_parameters.outputs()
    path = next(p for p in outputs if p.name == "gait_controller.yaml")
    monkeypatch.setattr(nabi_parameters, "outputs", lambda: {tmp_path / "x.yaml": outputs[path] + "# edited\n"})
    (tmp_path / "x.yaml").write_text(outputs[path])
    assert nabi_parameters.main(["--check"]) == 1


def flattened(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flattened(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def built(cls, params_file: Path):
    context = rclpy.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(params_file)], context=context)
    node = cls(context=context)
    try:
        from nabi_ros.parameters import undeclared_overrides
        return node, undeclared_overrides(node), {n: node.get_parameter(n).value
                                                  for n in node.list_parameters([], 0).names}
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


@pytest.mark.parametrize("variant", ["sim", "robot"])
def test_each_yaml_holds_every_declared_parameter_and_gives_the_configuration(variant):
    import yaml

    from nabi_control.core.config import GaitControllerConfig
    from nabi_control.gait_controller_node import GaitControllerNode
    from nabi_estimation.core.ekf import noise_model
    from nabi_estimation.estimator_node import EstimatorNode
    directory, values = nabi_parameters.VARIANTS[variant]
    for name, cls in (("gait_controller", GaitControllerNode), ("estimator", EstimatorNode)):
        path = directory / f"{name}.yaml"
        shipped = flattened(yaml.safe_load(path.read_text())["/**"]["ros__parameters"])
        node, unknown, declared = built(cls, path)
        assert unknown == [], f"{path}: {unknown}"
        missing = set(declared) - set(shipped) - {"start_type_description_service"}
        assert not missing, f"{path} lacks {sorted(missing)}"
        for key, value in values[name].items():
            assert shipped[key] == value and declared[key] == value, key
    controller, _, _ = built(GaitControllerNode, directory / "gait_controller.yaml")
    assert controller.controller.config == GaitControllerConfig(control_period_s=0.001)
    estimator, _, _ = built(EstimatorNode, directory / "estimator.yaml")
    assert estimator.filter.config == noise_model(values["estimator"]["noise_model"])


def test_every_yaml_file_shipped_is_a_generated_one():
    generated = {path for path in nabi_parameters.outputs() if path.suffix == ".yaml"}
    shipped = {path for directory, _ in nabi_parameters.VARIANTS.values() for path in directory.glob("*.yaml")}
    assert shipped == generated, f"not generated: {sorted(shipped - generated)}"
    runs = {node for node, (_, variants, _) in nabi_parameters.NODES.items() if variants}
    assert runs == {"gait_controller", "estimator", "sim", "hold_peer", "bear_manager", "imu_manager",
                    "hil_world", "recorder"}


def declared_from(path: Path, table: dict) -> tuple[list, dict]:
    """(the keys of `path` a node declaring `table` does not declare, {name: value} it gets): the
    node's own declaration code (nabi_ros.parameters.declare_parameters) on a bare node."""
    from nabi_ros.parameters import undeclared_overrides
    from nabi_ros.parameters import declare_parameters
    context = rclpy.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=context)
    node = rclpy.create_node("node", context=context)
    try:
        values = declare_parameters(node, {n: s for n, s in table.items() if n != "use_sim_time"})
        values["use_sim_time"] = node.get_parameter("use_sim_time").value
        return undeclared_overrides(node), values
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


@pytest.mark.parametrize("variant", ["sim", "robot"])
def test_every_node_gets_its_variants_values_from_its_yaml(variant):
    """Declared with the code's defaults (the node's PARAMS), each node's YAML gives it the
    variant's values (the table's), and holds no key the node does not declare."""
    import yaml
    directory, values = nabi_parameters.VARIANTS[variant]
    for node, table in nabi_parameters.tables(variant).items():
        path = directory / f"{node}.yaml"
        shipped = flattened(yaml.safe_load(path.read_text())["/**"]["ros__parameters"])
        assert list(shipped) == list(table), path
        code = {"use_sim_time": table["use_sim_time"], **nabi_parameters.declared(node, values.get(node, {}))}
        unknown, got = declared_from(path, code)
        assert unknown == [], f"{path}: {unknown}"
        assert got == {name: s.default for name, s in table.items()}, path
