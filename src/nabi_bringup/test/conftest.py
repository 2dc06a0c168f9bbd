"""Fixtures of nabi_bringup's tests."""
import pytest

from bringup_graph_helpers import stop_process


@pytest.fixture
def processes():
    """Processes a test starts (in their own sessions); every one is stopped at the end."""
    started = []
    yield started
    for proc in started:
        stop_process(proc)
