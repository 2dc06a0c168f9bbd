"""The start scripts' supervisor against real child processes (small Python scripts)."""
import os
import time
from pathlib import Path

import pytest

from nabi_bringup.supervisor import NodeSpec, Supervisor

SLEEPER = "import time\nwhile True:\n    time.sleep(0.05)\n"
STUBBORN = ("import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
            "signal.signal(signal.SIGTERM, signal.SIG_IGN)\nwhile True:\n    time.sleep(0.05)\n")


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
    time.sleep(0.3)  # let it install its handlers
    sup.request_stop()
    started = time.monotonic()
    outcome = sup.wait()
    assert outcome.exit_code == 0 and outcome.returncodes["stubborn"] == -9
    assert time.monotonic() - started < 3.0
    assert not alive(pid)
