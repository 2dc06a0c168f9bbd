"""The gait controller node built in the test's own process, for the tests that give it the
bytes its subscriptions would get and read what it says: its log lines are kept, not written."""
from __future__ import annotations

from contextlib import contextmanager

import rclpy


class LineLogger:
    """A stand-in for the node's logger: (level, text) per line, in order."""

    def __init__(self):
        self.lines: list[tuple[str, str]] = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))

    def error(self, text):
        self.lines.append(("error", text))


@contextmanager
def gait_controller_in_process(args=None):
    """A GaitControllerNode in a context of its own (rclpy.init args: `args`), its log lines in
    node.lines; destroyed and its context shut down afterwards."""
    from nabi_control.gait_controller_node import GaitControllerNode
    context = rclpy.Context()
    rclpy.init(args=args, context=context)
    node = GaitControllerNode(context=context)
    logger = LineLogger()
    node.get_logger = lambda: logger
    node.lines = logger.lines
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
