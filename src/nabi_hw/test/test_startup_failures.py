"""Failing fast and loudly at start: a bad hardware YAML stops a manager naming the key, a
missing port names the port, and `scripts/nabi robot` with no hardware commands nothing."""
from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from hw_graph import SRC, Processes, domain_id, wait_for, write_config

pytestmark = pytest.mark.timeout(120)


@pytest.mark.parametrize("case, expect", [
    ("bad_ids", "chains.front.ids"),
    ("missing_port", "front_port"),
    ("bad_chain", "parameter chain must be one of"),
    ("sim_time", "use_sim_time"),
])
def test_bear_manager_exits_2_naming_the_problem(tmp_path, case, expect):
    procs = Processes(tmp_path, domain_id(10))
    port = str(tmp_path / "front_port")  # never created
    if case == "bad_ids":
        config = write_config(tmp_path, {"front": port}, chains={"front": {"ids": [1, 2]}})
    else:
        config = write_config(tmp_path, {"front": port})
    chain = "left" if case == "bad_chain" else "front"
    extra = ("-p", "use_sim_time:=true") if case == "sim_time" else ()
    try:
        proc = procs.start("bear_front", "-m", "nabi_hw.nodes.bear_manager", "--ros-args",
                           "-p", f"chain:={chain}", "-p", f"config_file:={config}", *extra)
        wait_for(lambda: proc.poll() is not None, 60, "the manager to give up",
                 detail=procs.logs)
        assert proc.returncode == 2, procs.logs()
        assert expect in procs.log("bear_front"), procs.logs()
    finally:
        procs.stop_all()


def _start_robot(*args: str, env_extra: dict | None = None) -> tuple[subprocess.CompletedProcess, float]:
    env = dict(os.environ)
    paths = [str(SRC / "nabi_bringup"), str(SRC / "nabi_hw"), str(SRC / "nabi_msgs")]
    env["PYTHONPATH"] = os.pathsep.join(paths + [env.get("PYTHONPATH", "")])
    env.update(env_extra or {})
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-m", "nabi_bringup.start_robot", *args],
                         capture_output=True, text=True, env=env, timeout=60)
    return out, time.monotonic() - t0


def test_start_robot_without_hardware_fails_fast_naming_the_port():
    out, elapsed = _start_robot()  # the shipped hardware.yaml: /dev/nabi_* do not exist here
    assert out.returncode == 2, out
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "/dev/nabi_bear_front" in lines[0] and "Nothing started" in lines[0]
    assert "started" not in out.stdout
    assert elapsed < 30


def test_start_robot_names_only_the_missing_port(tmp_path):
    front, back = tmp_path / "front", tmp_path / "back"
    front.write_text("")
    back.write_text("")
    config = write_config(tmp_path, {"front": str(front), "back": str(back),
                                     "imu": str(tmp_path / "imu")})
    out, _ = _start_robot("--config", str(config))
    assert out.returncode == 2, out
    assert str(tmp_path / "imu") in out.stderr and str(front) not in out.stderr
    assert "started" not in out.stdout


def test_start_robot_rejects_a_bad_config_naming_the_key(tmp_path):
    config = write_config(tmp_path, {}, chains={"back": {"polarity": [1, 2, 1]}})
    out, _ = _start_robot("--config", str(config))
    assert out.returncode == 2 and "chains.back.polarity" in out.stderr, out
