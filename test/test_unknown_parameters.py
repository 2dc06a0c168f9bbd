"""A parameter a node does not declare -- a misspelt key in a YAML file or on the command line --
stops the node at start with one line naming it and exit status 2 (issue 19 item 4: rclpy ignores
it silently, and with `clock_mdoe` the simulated robot ran on the default clock and fell): every
node the start scripts run (the simulator, the controller, the estimator, hold_peer, the HIL
world, both hardware managers, the recorder, teleop on its terminal; the start scripts' own
nodes take no parameters), as does a value the node does not accept (an unknown filter or noise
model), naming it; and
`scripts/nabi sim` refuses a wrong configuration directory, a missing or malformed YAML file and
such a key, with exit status 2, starting nothing that could move the robot."""
import subprocess
import sys
from pathlib import Path

import pytest

from nabi_testing.graph_processes import claim_domain, isolated_env
from nabi_testing import require

rclpy = require("rclpy")

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "src" / "nabi_bringup" / "config"


def _params_file(key: str, value: str, tmp_path) -> Path:
    """A YAML file that gives one parameter, a nested name as the shipped YAML writes it."""
    params = tmp_path / "params.yaml"
    *groups, leaf = key.split(".")
    nested = "".join(f"{'  ' * (2 + depth)}{group}:\n" for depth, group in enumerate(groups))
    params.write_text(f"/**:\n  ros__parameters:\n{nested}{'  ' * (2 + len(groups))}{leaf}: {value}\n")
    return params


def _start_with(module: str, key: str, value: str, tmp_path, *ros_args: str) -> subprocess.CompletedProcess:
    """The node started with one parameter from a YAML file (and `ros_args` after it); it is
    expected to exit at once."""
    env = isolated_env(claim_domain("unknown_parameters"))
    params = _params_file(key, value, tmp_path)
    return subprocess.run([sys.executable, "-m", module, "--ros-args", "--params-file", str(params), *ros_args],
                          env=env, capture_output=True, text=True, timeout=120, cwd=tmp_path)


@pytest.mark.parametrize("module, key", [
    ("nabi_sim.sim_node", "clock_mdoe"),
    ("nabi_control.gait_controller_node", "auto_stnad"),
    ("nabi_control.gait_controller_node", "pronk.thrust_extnesion_m"),
    ("nabi_estimation.estimator_node", "ekf.nis_gaet"),
    ("nabi_estimation.estimator_node", "drian_s"),
])
def test_a_parameter_the_node_does_not_declare_exits_2_naming_it(module, key, tmp_path):
    out = _start_with(module, key, "true", tmp_path)
    assert out.returncode == 2, out
    lines = [line for line in out.stderr.splitlines() if key in line]
    assert len(lines) == 1 and "not a parameter of" in lines[0], out.stderr
    assert "Traceback" not in out.stderr + out.stdout


HARDWARE_YAML = ROOT / "src" / "nabi_hw" / "config" / "hardware.yaml"


@pytest.mark.parametrize("module, ros_args", [
    ("nabi_sim.tools.hold_peer", ()),
    ("nabi_sim.hil_world_node", ("-p", f"hardware_config:={HARDWARE_YAML}")),
    ("nabi_hw.nodes.bear_manager", ("-p", "chain:=front")),
    ("nabi_hw.nodes.imu_manager", ()),
    ("nabi_bringup.recorder", ()),
], ids=lambda v: v if isinstance(v, str) else "")
def test_every_other_node_exits_2_naming_a_key_from_its_yaml_and_its_command_line(module, ros_args, tmp_path):
    """The nodes the start scripts run beside the simulator, the controller and the estimator:
    a key in the YAML and one on the command line that the node does not declare, both named in
    one line, before the node acts (the recorder makes no bag: nothing is left in its working
    directory)."""
    out = _start_with(module, "yaml_kee", "1.0", tmp_path, *ros_args, "-p", "cli_kee:=true")
    assert out.returncode == 2, out
    lines = [line for line in out.stderr.splitlines() if "yaml_kee" in line or "cli_kee" in line]
    assert len(lines) == 1 and "cli_kee, yaml_kee: not a parameter of" in lines[0], out.stderr
    assert "Traceback" not in out.stderr + out.stdout
    assert list(tmp_path.iterdir()) == [tmp_path / "params.yaml"], "the node left something behind"


def test_teleop_exits_2_naming_a_key_from_its_yaml_and_its_command_line(tmp_path):
    """teleop runs on the operator's terminal (it refuses to start without one): started on a
    pseudo-terminal, with the keys as the other nodes get them."""
    import os
    import pty
    import signal
    import threading
    params = _params_file("yaml_kee", "1.0", tmp_path)
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "nabi_bringup.teleop", "--ros-args", "--params-file",
                             str(params), "-p", "cli_kee:=true"],
                            env=isolated_env(claim_domain("unknown_parameters")), stdin=slave,
                            stdout=slave, stderr=subprocess.PIPE, text=True, start_new_session=True)
    os.close(slave)
    screen = []

    def read_screen() -> None:  # (a full terminal would block its writes)
        try:
            while chunk := os.read(master, 4096):
                screen.append(chunk)
        except OSError:  # the terminal closed with the process
            pass
    reader = threading.Thread(target=read_screen, daemon=True)
    reader.start()
    try:
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        os.close(master)
        reader.join(timeout=5)
    assert proc.returncode == 2, (err, b"".join(screen))
    lines = [line for line in err.splitlines() if "yaml_kee" in line or "cli_kee" in line]
    assert len(lines) == 1 and "cli_kee, yaml_kee: not a parameter of teleop" in lines[0], err
    assert "Traceback" not in err


def test_the_start_scripts_own_nodes_take_no_parameters(monkeypatch):
    """The supervisor's node (graph_alarm) and the HIL operator's run in the start script's
    process: they declare no parameter of their own and take none from its command line."""
    monkeypatch.setattr(sys, "argv", ["start_sim", "--ros-args", "-p", "bogus_kee:=true"])
    from nabi_bringup.graph_alarm import GraphAlarm
    from nabi_bringup.hil_operator import HilOperator
    from nabi_ros.parameters import undeclared_overrides
    from nabi_ros.parameters import RCLPY_PARAMETERS
    alarm, operator = GraphAlarm(), HilOperator()
    try:
        for node in (alarm._node, operator._node):
            assert set(node.list_parameters([], 0).names) <= set(RCLPY_PARAMETERS), node.get_name()
            assert undeclared_overrides(node) == [] and not node._parameter_overrides, node.get_name()
    finally:
        alarm.close()
        operator._node.destroy_node()  # (never started: close() would join its thread)
        rclpy.try_shutdown(context=operator._context)


@pytest.mark.parametrize("module, key, value", [
    ("nabi_estimation.estimator_node", "noise_model", "lab"),
    ("nabi_estimation.estimator_node", "estimator", "ukf"),
])
def test_a_value_the_node_does_not_accept_exits_2_naming_it(module, key, value, tmp_path):
    out = _start_with(module, key, value, tmp_path)
    assert out.returncode == 2, out
    lines = [line for line in out.stderr.splitlines() if key in line and value in line]
    assert len(lines) == 1, out.stderr
    assert "Traceback" not in out.stderr + out.stdout


def test_the_shipped_configuration_has_no_problems():
    from nabi_bringup import start_sim
    args = start_sim.parse_args(["--record", "/tmp/nabi-never-created-bag"])
    names = [spec.name for spec in start_sim.graph(args, CONFIG)]
    assert {"sim", "estimator", "gait_controller", "recorder"} <= set(names)
    assert start_sim.config_problems(CONFIG, names, CONFIG) == []


def test_config_problems_name_each_file(tmp_path):
    from nabi_bringup import start_sim
    names = ["sim", "estimator", "gait_controller"]
    assert "not a directory" in start_sim.config_problems(tmp_path / "nope", names, CONFIG)[0]
    (tmp_path / "sim.yaml").write_text("/**:\n  ros__parameters:\n    seed: [1, 2\n")
    (tmp_path / "estimator.yaml").write_text("/**:\n  seed: 1\n")
    problems = start_sim.config_problems(tmp_path, names, CONFIG)
    assert len(problems) == 3, problems
    assert "sim.yaml: not readable YAML" in problems[0]
    assert "estimator.yaml: /**: must hold a ros__parameters mapping" in problems[1]
    assert "gait_controller.yaml: missing" in problems[2]


@pytest.mark.parametrize("case", ["no_dir", "missing", "malformed"])
def test_scripts_nabi_sim_refuses_a_bad_configuration_with_exit_2_starting_nothing(case, tmp_path):
    config = tmp_path / "config"
    if case != "no_dir":
        config.mkdir()
        for f in CONFIG.glob("*.yaml"):
            (config / f.name).write_text(f.read_text())
    if case == "missing":
        (config / "gait_controller.yaml").unlink()
    if case == "malformed":
        (config / "sim.yaml").write_text("/**:\n  ros__parameters: [\n")
    env = isolated_env(claim_domain("unknown_parameters"))
    out = subprocess.run([sys.executable, "-m", "nabi_bringup.start_sim", "--headless", "--duration", "1",
                          "--config-dir", str(config)], env=env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2, out
    assert "nothing started" in out.stderr and "[nabi] started" not in out.stdout, out
    assert "Traceback" not in out.stderr + out.stdout


@pytest.mark.parametrize("file, right, wrong", [
    ("sim.yaml", "clock_mode:", "clock_mdoe:"),
    ("gait_controller.yaml", "auto_stand: true", "auto_stnad: true"),
])
def test_scripts_nabi_sim_with_a_misspelt_key_exits_2(file, right, wrong, tmp_path):
    """The key reaches the node, which refuses it before it acts; the graph stops and says so
    (the issue's case: `auto_stnad: true` in a copy of gait_controller.yaml)."""
    config = tmp_path / "config"
    config.mkdir()
    for f in CONFIG.glob("*.yaml"):
        (config / f.name).write_text(f.read_text())
    path = config / file
    assert right in path.read_text()
    path.write_text(path.read_text().replace(right, wrong))
    key = wrong.split(":")[0]
    env = isolated_env(claim_domain("unknown_parameters"))
    out = subprocess.run([sys.executable, "-m", "nabi_bringup.start_sim", "--headless", "--duration", "5",
                          "--config-dir", str(config)], env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 2, out
    assert key in out.stderr and "refused its configuration" in out.stderr, out.stderr
    lines = [line for line in out.stderr.splitlines() if key in line and "not a parameter of" in line]
    assert len(lines) == 1, out.stderr
