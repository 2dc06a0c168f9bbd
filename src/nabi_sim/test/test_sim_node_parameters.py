"""A wrong sim_node parameter stops the node at start with one line naming it and exit status 2
(no traceback, nothing simulated): a wrong type, a value out of range, an unknown choice."""
import subprocess
import sys

import pytest
from nabi_testing.graph_processes import isolated_env, claim_domain


@pytest.mark.parametrize("param, words", [
    ("lockstep_poll_s:=0", "a float needs a decimal point"),    # an integer for a float
    ("lockstep_poll_s:=5.0", "out of range"),
    ("clock_mode:=fast", "is not one of"),
    ("imu_rate_hz:=500.0", "is not 400 or 800"),
])
def test_bad_parameter_exits_2_naming_it(param, words):
    env = isolated_env(claim_domain("sim_node_parameters"))
    out = subprocess.run([sys.executable, "-m", "nabi_sim.sim_node", "--ros-args", "-p", param],
                         env=env, capture_output=True, text=True, timeout=60)
    name = param.split(":=")[0]
    assert out.returncode == 2, out
    assert f"parameter {name}" in out.stderr and words in out.stderr, out.stderr
    assert "Traceback" not in out.stderr + out.stdout


def test_a_malformed_real_time_request_exits_2_naming_it():
    env = dict(isolated_env(claim_domain("sim_node_parameters")), NABI_RT="fifo:80 cores=1")
    out = subprocess.run([sys.executable, "-m", "nabi_sim.sim_node"], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2, out
    assert "NABI_RT: 'cores=1' is not" in out.stderr and "Traceback" not in out.stderr + out.stdout
