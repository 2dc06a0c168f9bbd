"""Shared fixtures: unique link paths for pty emulators, cleaned up after each test."""
import os
import tempfile

import pytest


@pytest.fixture
def link_dir():
    with tempfile.TemporaryDirectory(prefix="nabi_hw_") as d:
        yield d


@pytest.fixture
def link_path(link_dir):
    return os.path.join(link_dir, "port")


def open_fds() -> int:
    """Open file descriptors of this process, leaving out the ROS domain claims
    (nabi_testing.graph_processes.claim_domain holds one lock file per claimed domain on purpose)."""
    n = 0
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:  # the descriptor listdir itself used
            continue
        n += "/nabi_ros_domains/" not in target
    return n


@pytest.fixture(autouse=True)
def no_leaked_threads_or_fds():
    """Every test cleans up its emulator threads, ptys and files."""
    import threading
    import time

    before = set(threading.enumerate())
    fds_before = open_fds()
    yield
    deadline = time.monotonic() + 2.0
    while True:
        extra = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        if not extra or time.monotonic() > deadline:
            break
        time.sleep(0.01)
    assert not extra, f"threads left running: {extra}"
    fds_after = open_fds()
    assert fds_after <= fds_before, f"file descriptors leaked: {fds_before} -> {fds_after}"
