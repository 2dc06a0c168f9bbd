"""Pieces the hardware manager nodes share: the system clock, the node base.

Same conventions as the simulator node (nabi_sim.sim_node): QoS from nabi_ros.qos (state topics
STATE_QOS: reliable, depth 300), parameters from one PARAMS table per node (nabi_ros.parameters:
typed, described, read-only), one status per loop on diagnostics (nabi_ros.diagnostics), the
node main nabi_ros.run_node.
"""
from __future__ import annotations

from rclpy.node import Node

from nabi_model.errors import NabiError
from nabi_ros import running


def require_system_clock(node: Node) -> None:
    """The hardware is the clock: stamps come from the system clock (and the VN-100's own
    clock mapped onto it), so use_sim_time is refused loudly rather than silently mixed."""
    if node.get_parameter("use_sim_time").value:
        raise NabiError("parameter use_sim_time: the hardware managers stamp with the system "
                        "clock; run them without use_sim_time")


class HardwareNode(Node):
    """Base of the hardware manager nodes, run by `nabi_ros.run_node`.

    Subclasses provide ``start()`` (open the device, raising NabiError when it cannot, and start
    their device loop in ``self._thread``) and ``shutdown()`` (stop their loop, leave the device
    safe); the loop runs in its own thread while the main thread spins for callbacks.
    """

    _thread = None  # the device loop's thread, once start() made it

    @property
    def running(self) -> bool:
        """Whether the device loop's thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def run(self, executor) -> int:
        self.start()
        # SIGINT / SIGTERM end the loop (nabi_ros.on_stop_signal); spin until then
        while running() and self.running:
            executor.spin_once(timeout_sec=0.1)
        return 0

    def close(self) -> None:
        self.shutdown()
