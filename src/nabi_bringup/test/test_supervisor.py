"""The start scripts' supervisor against real child processes (small Python scripts)."""
import dataclasses
import os
import signal
import sys
import time
from pathlib import Path

import pytest

from nabi_bringup.supervisor import NodeSpec, Supervisor

SLEEPER = "import time\nwhile True:\n    time.sleep(0.05)\n"
STUBBORN = ("import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
            "signal.signal(signal.SIGTERM, signal.SIG_IGN)\nwhile True:\n    time.sleep(0.05)\n")


def wait_until(condition, what: str, timeout_s: float = 30.0) -> None:
    """Poll `condition()` until true; the timeout only bounds a failure."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out after {timeout_s:.0f} s waiting for {what}"
        time.sleep(0.01)


def ignores(pid: int, *signals: int) -> bool:
    """True once the process ignores every one of `signals` (SigIgn in /proc/<pid>/status)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    mask = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigIgn:")), 16)
    return all(mask >> (sig - 1) & 1 for sig in signals)


def make_exe(prefix: Path, package: str, name: str, body: str) -> NodeSpec:
    path = prefix / "lib" / package / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(body)
    path.chmod(0o755)
    return NodeSpec(name, package, name)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0); the supervisor reaps its children, so this is rare
    return not Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"


@pytest.fixture
def prefix(tmp_path):
    return tmp_path / "install"


def test_missing_executables_are_reported_not_started(prefix):
    present = make_exe(prefix, "pkg_a", "node_a", SLEEPER)
    missing = NodeSpec("node_b", "pkg_b", "node_b")
    sup = Supervisor(prefix)
    assert sup.available([present, missing]) == ([present], [missing])


def test_a_dying_node_is_named_and_the_rest_are_stopped(prefix):
    sup = Supervisor(prefix, stop_timeout_s=1.0)
    sup.start(make_exe(prefix, "p", "healthy", SLEEPER))
    sup.start(make_exe(prefix, "p", "crasher", "import sys, time\ntime.sleep(0.3)\nsys.exit(3)\n"))
    pids = [p.pid for p in sup._procs.values()]
    outcome = sup.wait()
    assert outcome.exit_code == 1 and outcome.dead_node == "crasher"
    assert "exit status 3" in outcome.reason
    assert outcome.returncodes["healthy"] is not None
    assert not any(alive(pid) for pid in pids)


def test_a_finisher_ending_cleanly_ends_the_graph_with_status_zero(prefix):
    sup = Supervisor(prefix, stop_timeout_s=1.0)
    sup.start(make_exe(prefix, "p", "sim", "import time\ntime.sleep(0.2)\n"))
    sup.start(make_exe(prefix, "p", "other", SLEEPER))
    outcome = sup.wait(finishers=("sim",))
    assert outcome.exit_code == 0 and outcome.dead_node is None


def test_stop_escalates_to_sigkill_for_a_node_that_ignores_signals(prefix):
    sup = Supervisor(prefix, stop_timeout_s=0.3)
    sup.start(make_exe(prefix, "p", "stubborn", STUBBORN))
    pid = sup._procs["stubborn"].pid
    wait_until(lambda: ignores(pid, signal.SIGINT, signal.SIGTERM), "the child to install its handlers")
    sup.request_stop()
    started = time.monotonic()
    outcome = sup.wait()
    assert outcome.exit_code == 0 and outcome.returncodes["stubborn"] == -9
    assert time.monotonic() - started < 3.0
    assert not alive(pid)


def test_on_a_death_the_command_side_stops_first_the_graph_is_told_then_the_robot_side(prefix):
    from nabi_bringup.supervisor import STAGE_OBSERVER, STAGE_ROBOT
    told = []

    def on_failure(dead, grace_s):
        told.append((dead, grace_s, {n: p.poll() is None for n, p in sup._procs.items()}))

    sup = Supervisor(prefix, stop_timeout_s=1.0, damping_grace_s=0.25, on_failure=on_failure)
    robot = make_exe(prefix, "p", "robot", SLEEPER)
    observer = make_exe(prefix, "p", "observer", SLEEPER)
    sup.start(NodeSpec(robot.name, robot.package, robot.executable, stage=STAGE_ROBOT))
    sup.start(NodeSpec(observer.name, observer.package, observer.executable, stage=STAGE_OBSERVER))
    sup.start(make_exe(prefix, "p", "controller", SLEEPER))
    sup.start(make_exe(prefix, "p", "crasher", "import sys, time\ntime.sleep(0.3)\nsys.exit(4)\n"))
    outcome = sup.wait()
    assert outcome.dead_node == "crasher" and outcome.exit_code == 1
    (dead, grace, alive_then), = told
    assert dead == "crasher" and grace == 0.25
    assert alive_then == {"robot": True, "observer": True, "controller": False, "crasher": False}
    assert all(code is not None for code in outcome.returncodes.values())


def test_a_node_that_must_exit_cleanly_fails_the_graph_when_it_does_not(prefix):
    grumpy = ("import signal, sys, time\nsignal.signal(signal.SIGINT, lambda *a: sys.exit(3))\n"
              "while True:\n    time.sleep(0.05)\n")
    spec = make_exe(prefix, "p", "recorder", grumpy)
    sup = Supervisor(prefix, stop_timeout_s=1.0)
    sup.start(NodeSpec(spec.name, spec.package, spec.executable, check_exit=True))
    sup.start(make_exe(prefix, "p", "sim", "import time\ntime.sleep(0.5)\n"))
    outcome = sup.wait(finishers=("sim",))
    assert outcome.exit_code == 1 and outcome.dead_node == "recorder"
    assert "did not stop cleanly (exit status 3)" in outcome.reason


def test_a_node_not_installed_runs_from_its_module(prefix):
    spec = NodeSpec("mod", "nowhere", "nothing", ("-p", "x:=1"), module="nabi_bringup.supervisor")
    absent = NodeSpec("gone", "nowhere", "nothing", module="no_such_package.node")
    sup = Supervisor(prefix)
    assert sup.available([spec, absent]) == ([spec], [absent])
    assert spec.command(prefix)[1:] == ["-m", "nabi_bringup.supervisor", "--ros-args", "-p", "x:=1"]


def test_nodes_do_not_outlive_a_killed_supervisor(tmp_path):
    """PR_SET_PDEATHSIG: even a SIGKILLed start script leaves no orphan behind."""
    import signal
    import subprocess
    script = tmp_path / "start.py"
    script.write_text(
        "import sys, time\nfrom pathlib import Path\n"
        "sys.path.insert(0, %r)\n"
        "from test_supervisor import SLEEPER, make_exe\n"
        "from nabi_bringup.supervisor import Supervisor\n"
        "prefix = Path(%r)\nsup = Supervisor(prefix)\nsup.start(make_exe(prefix, 'p', 'child', SLEEPER))\n"
        "print(sup._procs['child'].pid, flush=True)\ntime.sleep(60)\n" % (str(Path(__file__).parent), str(tmp_path)))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        line = proc.stdout.readline()
        while line.startswith("[nabi]"):
            line = proc.stdout.readline()
        child = int(line)
        assert alive(child)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and alive(child):
            time.sleep(0.05)
        assert not alive(child), "the child outlived its supervisor"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        if "child" in locals() and alive(child):
            os.kill(child, signal.SIGKILL)


def test_a_node_gets_its_real_time_request_in_its_environment(prefix, tmp_path):
    out = tmp_path / "env.txt"
    body = f"import os\nopen({str(out)!r}, 'w').write(os.environ.get('NABI_RT', '<unset>'))\n"
    spec = make_exe(prefix, "p", "sim", body)
    sup = Supervisor(prefix, stop_timeout_s=1.0)
    sup.start(dataclasses.replace(spec, realtime="fifo:80 cpus=1"))
    assert sup.wait(finishers=("sim",)).exit_code == 0
    assert out.read_text() == "fifo:80 cpus=1"
    sup = Supervisor(prefix, stop_timeout_s=1.0)
    sup.start(spec, env={k: v for k, v in os.environ.items() if k != "NABI_RT"})  # no request
    assert sup.wait(finishers=("sim",)).exit_code == 0
    assert out.read_text() == "<unset>"


def test_the_alarm_keeps_saying_a_node_died_for_the_grace_period(monkeypatch):
    """A subscriber that discovers the alarm only after the death still hears why the graph is
    damping: the ERROR is repeated while the alarm commands damping (published once, it was lost
    to a watcher that had not discovered the alarm yet)."""
    import threading

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from nabi_bringup.graph_alarm import GraphAlarm
    from nabi_testing.graph_processes import claim_domain
    monkeypatch.setenv("ROS_DOMAIN_ID", str(claim_domain("graph_alarm_repeat")))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    grace_s = 8.0
    alarm = GraphAlarm("/alarm_repeat")
    said = threading.Event()
    publish = alarm._diag.publish

    def publish_and_note(msg):
        publish(msg)
        said.set()
    alarm._diag.publish = publish_and_note
    died = threading.Thread(target=alarm.node_died, args=("estimator", grace_s, -9))
    died.start()
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        assert said.wait(timeout=30), "the alarm never said a node died"
        # (the first ERROR is out before this subscriber exists)
        node = rclpy.create_node("late_listener", namespace="/alarm_repeat", context=context)
        heard = []
        node.create_subscription(DiagnosticArray, "diagnostics",
                                 lambda m: heard.extend(s.message for s in m.status), 10)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + grace_s - 0.5
        while time.monotonic() < deadline and not heard:
            executor.spin_once(timeout_sec=0.05)
        assert heard and "node estimator died" in heard[0]
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        died.join()
        alarm.close()
