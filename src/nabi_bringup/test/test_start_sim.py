"""The start script's options and configuration, and the command lines of the other tools."""
import dataclasses
from pathlib import Path

import pytest
import yaml

from nabi_bringup import record_cli, start_sim, teleop
from nabi_bringup.supervisor import STAGE_COMMAND, STAGE_OBSERVER, STAGE_ROBOT

CONFIG = Path(__file__).resolve().parents[1] / "config"


def specs(argv, config_dir=CONFIG):
    return {s.name: s for s in start_sim.graph(start_sim.parse_args(argv), config_dir)}


def param(spec, name):
    """The value the command line sets last for parameter `name` (later -p wins)."""
    values = [spec.ros_args[i + 1].split(":=", 1)[1] for i, a in enumerate(spec.ros_args)
              if a == "-p" and spec.ros_args[i + 1].startswith(f"{name}:=")]
    return values[-1] if values else None


def test_options_reach_the_nodes_after_their_yaml_files(tmp_path):
    bag = tmp_path / "bag"
    graph = specs(["--headless", "--duration", "2.5", "--gait", "pronk", "--seed", "7", "--record", str(bag),
                   "--namespace", "robot1/"])
    sim = graph["sim"]
    assert (param(sim, "seed"), param(sim, "duration_s"), param(sim, "headless"), param(sim, "viewer")) == \
        ("7", "2.5", "true", "false")
    args = list(sim.ros_args)
    assert args.index("--params-file") < args.index("seed:=7") - 1, "the options override the file"
    assert args[args.index("--params-file") + 1] == str(CONFIG / "sim.yaml")
    assert param(graph["gait_controller"], "initial_gait") == "pronk"
    assert param(graph["recorder"], "output_dir") == str(bag.absolute())
    assert param(graph["recorder"], "await_simulator_end") == "true"   # stopped after the sim
    for spec in graph.values():
        assert spec.ros_args[:2] == ("-r", "__ns:=/robot1")
        # the simulated clock only where a node's own clock decides something (each subscriber
        # receives /clock 250 times a second)
        assert param(spec, "use_sim_time") == ("true" if spec.name == "gait_controller" else None)
        # the graph's own clock: two namespaced graphs on one domain shared /clock (issue 19.5)
        assert spec.ros_args[2:4] == ("-r", "/clock:=/robot1/clock")
    assert load("estimator")["use_sim_time"] is False  # (the file would set it otherwise)
    hold_peer = specs(["--headless", "--controller", "hold_peer"])["hold_peer"]
    assert param(hold_peer, "use_sim_time") == "true"
    assert hold_peer.ros_args[hold_peer.ros_args.index("--params-file") + 1] == str(CONFIG / "hold_peer.yaml")
    assert all("/clock:=" not in a for spec in specs(["--headless"]).values() for a in spec.ros_args)
    assert (sim.stage, graph["gait_controller"].stage, graph["recorder"].stage) == \
        (STAGE_ROBOT, STAGE_COMMAND, STAGE_OBSERVER)
    assert graph["recorder"].check_exit


def test_viewer_and_defaults():
    sim = specs(["--viewer"])["sim"]
    assert (param(sim, "headless"), param(sim, "viewer")) == ("false", "true")
    sim = specs([])["sim"]
    assert param(sim, "headless") is None and param(sim, "viewer") is None, "sim.yaml decides"
    assert "recorder" not in specs([])
    graph = specs(["--controller", "hold_peer"])
    assert "hold_peer" in graph and "gait_controller" not in graph


@pytest.mark.parametrize("argv", [["--duration", "0"], ["--duration", "nan"], ["--gait", "moonwalk"],
                                  ["--headless", "--viewer"], ["--namespace", "1bad"], ["--seed", "-1"],
                                  ["--damping-grace", "-1"]])
def test_bad_options_are_refused(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        start_sim.parse_args(argv)
    assert exit_info.value.code == 2


def test_a_bag_directory_is_never_appended_to(tmp_path, capsys):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "metadata.yaml").write_text("")
    with pytest.raises(SystemExit):
        start_sim.parse_args(["--record", str(tmp_path / "old")])
    assert "not empty" in capsys.readouterr().err


def load(name):
    doc = yaml.safe_load((CONFIG / f"{name}.yaml").read_text())
    assert list(doc) == ["/**"] and list(doc["/**"]) == ["ros__parameters"], f"{name}.yaml: /**: ros__parameters:"
    return doc["/**"]["ros__parameters"]


def test_every_node_has_its_yaml_file():
    for name in ("sim", "estimator", "gait_controller", "recorder", "hold_peer"):
        assert isinstance(load(name), dict)


def test_record_cli_builds_the_recorder_command_line(tmp_path):
    args = record_cli.parse_args([str(tmp_path / "b"), "--topics", "joint_states", "/clock", "--duration", "3",
                                  "--namespace", "ns"])
    ros = record_cli.ros_arguments(args)
    assert ros[0] == "--ros-args" and "__ns:=/ns" in ros
    assert "topics:=[joint_states, /clock]" in ros and "duration_s:=3.0" in ros
    assert f"output_dir:={(tmp_path / 'b').absolute()}" in ros
    with pytest.raises(SystemExit):
        record_cli.parse_args([str(tmp_path), "--topics", "a,b"])


def test_teleop_options_become_ros_parameters():
    assert teleop.ros_arguments([]) == []
    ros = teleop.ros_arguments(["--namespace", "/r1/", "--max-linear", "0.3", "--stamped",
                                "--ros-args", "-p", "rate_hz:=10.0"])
    assert ros == ["--ros-args", "-r", "__ns:=/r1", "-p", "max_linear_m_s:=0.3", "-p", "stamped:=true",
                   "-p", "rate_hz:=10.0"]


def test_the_clock_is_realtime_unless_lockstep_is_asked_for():
    assert param(specs([])["sim"], "clock_mode") == "realtime"
    assert param(specs(["--clock", "lockstep"])["sim"], "clock_mode") == "lockstep"
    with pytest.raises(SystemExit):
        start_sim.parse_args(["--clock", "fast"])


def test_every_node_gets_its_real_time_treatment_unless_scheduling_is_normal(tmp_path):
    graph = specs(["--record", str(tmp_path / "bag")])
    for name in ("sim", "gait_controller", "estimator", "recorder"):
        assert graph[name].realtime == start_sim.REALTIME[name]
    assert "fifo" in graph["sim"].realtime and "cpus=1" in graph["sim"].realtime
    assert "cpus=0" in graph["gait_controller"].realtime, "the 1 kHz path: a core each"
    held = specs(["--controller", "hold_peer"])
    assert held["hold_peer"].realtime == start_sim.REALTIME["hold_peer"]
    normal = specs(["--scheduling", "normal", "--record", str(tmp_path / "bag2")])
    assert all(spec.realtime == "" for spec in normal.values())


def test_the_loops_keep_the_cpus_polling_unless_deep_idle_is_asked_for(tmp_path):
    from nabi_model.realtime import RealtimeRequest
    from nabi_bringup import start_hil, start_robot
    from nabi_hw.config import default_config_path
    polling = specs([])
    for name in ("sim", "gait_controller"):
        assert RealtimeRequest.parse(polling[name].realtime).cpu_latency_us == 0
    deep = specs(["--cpu-idle", "deep"])
    for name, spec in deep.items():   # the same treatment but for the request
        assert RealtimeRequest.parse(spec.realtime) == dataclasses.replace(
            RealtimeRequest.parse(polling[name].realtime), cpu_latency_us=None)
    robot = start_robot.graph(default_config_path(), "", "rt", "deep")
    assert all(RealtimeRequest.parse(s.realtime).cpu_latency_us is None for s in robot)
    assert any(RealtimeRequest.parse(s.realtime).cpu_latency_us == 0
               for s in start_robot.graph(default_config_path(), ""))
    assert RealtimeRequest.parse(start_hil.WORLD_REALTIME).cpu_latency_us == 0
    with pytest.raises(SystemExit):
        start_sim.parse_args(["--cpu-idle", "sometimes"])


def test_the_real_time_table_parses():
    from nabi_model.realtime import RealtimeRequest
    from nabi_bringup import start_robot
    for text in list(start_sim.REALTIME.values()) + list(start_robot.REALTIME.values()):
        assert RealtimeRequest.parse(text).text() == text


def test_the_robot_graph_gets_the_same_treatment(tmp_path):
    from nabi_bringup import start_robot
    from nabi_hw.config import default_config_path
    graph = {s.name: s for s in start_robot.graph(default_config_path(), "")}
    assert {name: spec.realtime for name, spec in graph.items()} == start_robot.REALTIME
    assert all(s.realtime == "" for s in start_robot.graph(default_config_path(), "", "normal"))


def test_the_world_is_held_only_for_topics_the_recorder_takes(tmp_path):
    """With --record and a recorder.yaml that names topics, the simulator waits at its first
    state for those of the per-period streams only (it waited start_timeout_s for the others,
    which the recorder never subscribes to, and then warned)."""
    import shutil
    config = tmp_path / "config"
    shutil.copytree(CONFIG, config)
    rec = config / "recorder.yaml"
    rec.write_text(rec.read_text().replace("topics: []", 'topics: ["/sim/ground_truth", "odom", "diagnostics"]'))
    held = param(specs(["--headless", "--record", str(tmp_path / "bag")], config)["sim"], "start_recorded_topics")
    assert held == "[sim/ground_truth, odom]"
    every = param(specs(["--headless", "--record", str(tmp_path / "bag2")])["sim"], "start_recorded_topics")
    assert every.startswith("[joint_states, imu/data, sim/ground_truth") and "gait/state" in every
    # in a namespace: an absolute name inside it counts, one outside the graph does not
    rec.write_text(rec.read_text().replace('["/sim/ground_truth", "odom", "diagnostics"]',
                                           '["/sim/ground_truth", "/robot1/odom", "gait/state"]'))
    held = param(specs(["--headless", "--record", str(tmp_path / "bag3"), "--namespace", "robot1"],
                       config)["sim"], "start_recorded_topics")
    assert held == "[odom, gait/state]"


def test_param_and_video_reach_their_node_last(tmp_path):
    """--param NODE:NAME:=VALUE wins over the files and the options; --video sets the
    simulator's render_path; a node not in the graph, a malformed override and a video that is
    not .gif/.mp4 or already exists are refused (exit 2) before anything starts."""
    video = tmp_path / "run.gif"
    graph = specs(["--gait", "walk", "--param", "gait_controller:initial_gait:=stand",
                   "--param", "gait_controller:turning_gaits:=walk,pronk", "--param", "sim:seed:=3",
                   "--video", str(video)])
    assert param(graph["gait_controller"], "initial_gait") == "stand"
    assert param(graph["gait_controller"], "turning_gaits") == "walk,pronk"
    assert param(graph["sim"], "seed") == "3"
    assert param(graph["sim"], "render_path") == str(video)
    assert param(graph["estimator"], "seed") is None
    (tmp_path / "old.mp4").write_bytes(b"")
    for argv in (["--param", "recorder:topics:=[]"], ["--param", "gait_controller:auto_stand"],
                 ["--param", "nobody:x:=1"], ["--video", str(tmp_path / "run.avi")],
                 ["--video", str(tmp_path / "old.mp4")], ["--video", str(tmp_path / "no" / "run.gif")]):
        with pytest.raises(SystemExit) as exit_info:
            start_sim.parse_args(argv)
        assert exit_info.value.code == 2, argv
