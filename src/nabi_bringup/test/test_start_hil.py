"""`scripts/nabi hil`'s start script without starting anything: the hardware configuration it
hands the robot's processes (only the ports, and with --bus-rate-hz the rates, differ from the
shipped one), the world's command line, the robot's processes unchanged, and bad options."""
from __future__ import annotations

import pytest
import yaml

from nabi_bringup import start_hil, start_robot
from nabi_hw.config import default_config_path, load_hardware_config


def test_the_hil_configuration_differs_from_the_shipped_one_only_in_ports(tmp_path):
    shipped = yaml.safe_load(default_config_path().read_text())
    out = start_hil.hil_hardware_config(default_config_path(), tmp_path)
    hil = yaml.safe_load(out.read_text())
    assert hil["chains"]["front"]["port"] == str(tmp_path / "bear_front")
    assert hil["imu"]["port"] == str(tmp_path / "imu")
    for section in (hil, shipped):
        for chain in section["chains"].values():
            chain.pop("port")
        section["imu"].pop("port")
    assert hil == shipped
    assert set(load_hardware_config(out).ports().values()) == {
        str(tmp_path / "bear_front"), str(tmp_path / "bear_back"), str(tmp_path / "imu")}


def test_bus_rate_sets_the_cycle_cap_and_the_joint_state_rate(tmp_path):
    cfg = load_hardware_config(start_hil.hil_hardware_config(default_config_path(), tmp_path, 500.0))
    assert {c.max_cycle_rate_hz for c in cfg.chains.values()} == {500.0}
    assert {c.publish_rate_hz for c in cfg.chains.values()} == {500.0}
    assert start_hil.bus_rate_hz("config") is None and start_hil.bus_rate_hz("250") == 250.0


@pytest.mark.parametrize("rate_hz", [None, 500.0])
def test_the_controller_is_told_the_joint_state_rate_of_the_configuration(tmp_path, rate_hz):
    config = start_hil.hil_hardware_config(default_config_path(), tmp_path, rate_hz)
    controller = {s.name: s for s in start_robot.graph(config, "", "rt")}["gait_controller"]
    expected = rate_hz or load_hardware_config(default_config_path()).chains["front"].publish_rate_hz
    assert f"joint_state_rate_hz:={expected}" in controller.ros_args


def test_the_robot_processes_are_those_of_scripts_nabi_robot(tmp_path):
    args = start_hil.parse_args(["--duration", "5", "--fault", "unplug:back@3+1",
                                 "--fault", "imu_crc@2", "--truth", str(tmp_path / "t.npz")])
    config = start_hil.hil_hardware_config(default_config_path(), tmp_path)
    robot = start_robot.graph(config, args.namespace, args.scheduling)
    assert [s.name for s in robot] == ["bear_front", "bear_back", "imu", "estimator", "gait_controller"]
    world = start_hil.world_spec(args, config, tmp_path / "r.json")
    assert world.module == "nabi_sim.core.hil_world" and world.check_exit
    assert world.realtime == start_hil.WORLD_REALTIME
    line = list(world.args)
    assert line[line.index("--hardware-config") + 1] == str(config)
    assert [line[i + 1] for i, a in enumerate(line) if a == "--fault"] == ["unplug:back@3+1", "imu_crc@2"]
    assert "--duration" not in line  # the start script stops the graph, the world last
    ros = start_hil.world_spec(start_hil.parse_args(["--world", "ros", "--fault", "stray:front@1"]),
                               config, None)
    assert ros.module == "nabi_sim.hil_world_node" and "faults:=['stray:front@1']" in ros.ros_args


@pytest.mark.parametrize("argv, message", [
    (["--fault", "melt:front@1"], "kind 'melt'"),
    (["--fault", "silent:front@1"], "silent needs CHAIN/ID"),
    (["--bus-rate-hz", "fast"], "a number of Hz"),
    (["--bus-rate-hz", "5"], "in [10, 10000]"),
    (["--duration", "-1"], "positive"),
])
def test_bad_options_are_refused_naming_them(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        start_hil.parse_args(argv)
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_a_bad_template_is_refused_before_anything_starts(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    data = yaml.safe_load(default_config_path().read_text())
    data["bear"]["force_gain_unit"] = "furlongs"
    bad.write_text(yaml.safe_dump(data))
    assert start_hil.main(["--config", str(bad), "--duration", "1"]) == 2
    assert "force_gain_unit" in capsys.readouterr().err


def test_every_node_gets_its_robot_yaml_before_its_options(tmp_path):
    """The managers, the estimator, the controller, the ROS world and the recorder each get their
    YAML of config/robot/ (scripts/nabi_parameters.py writes them), the options after it."""
    robot_dir = start_robot.default_config_dir()
    config = start_hil.hil_hardware_config(default_config_path(), tmp_path)
    args = start_hil.parse_args(["--world", "ros", "--record", str(tmp_path / "bag")])
    specs = [start_hil.world_spec(args, config, None), *start_robot.graph(config, ""),
             start_hil.recorder_spec(args)]
    files = {"world": "hil_world", "bear_front": "bear_manager", "bear_back": "bear_manager",
             "imu": "imu_manager", "estimator": "estimator", "gait_controller": "gait_controller",
             "recorder": "recorder"}
    assert [s.name for s in specs] == list(files)
    for spec in specs:
        line = list(spec.ros_args)
        at = line.index("--params-file")
        assert line[at + 1] == str(robot_dir / f"{files[spec.name]}.yaml"), spec.name
        assert "--params-file" not in line[at + 1:] and all(line.index(a) > at for a in line if a == "-p")
