"""A wrong sim_node parameter stops the node at start with one line naming it and exit status 2
(no traceback, nothing simulated): a wrong type, a value out of range, an unknown choice."""
import os
import subprocess
import sys

import pytest


@pytest.mark.parametrize("param, words", [
    ("lockstep_poll_s:=0", "a float needs a decimal point"),    # an integer for a float
    ("lockstep_poll_s:=5.0", "out of range"),
    ("clock_mode:=fast", "is not one of"),
    ("imu_rate_hz:=500.0", "is not 400 or 800"),
])
def test_bad_parameter_exits_2_naming_it(param, words):
    env = dict(os.environ, ROS_DOMAIN_ID=str(200 + os.getpid() % 30),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    out = subprocess.run([sys.executable, "-m", "nabi_sim.sim_node", "--ros-args", "-p", param],
                         env=env, capture_output=True, text=True, timeout=60)
    name = param.split(":=")[0]
    assert out.returncode == 2, out
    assert f"parameter {name}" in out.stderr and words in out.stderr, out.stderr
    assert "Traceback" not in out.stderr + out.stdout
