"""Fixtures of nabi_bringup's tests, and this package's benchmark scripts on the import path (the
trace tests check their parsers: loop_trace, sched_trace, vcpu_witness)."""
import sys
from pathlib import Path

import pytest

from nabi_testing.bringup_graph import stop_process

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


@pytest.fixture
def processes():
    """Processes a test starts (in their own sessions); every one is stopped at the end."""
    started = []
    yield started
    for proc in started:
        stop_process(proc)
