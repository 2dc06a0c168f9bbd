"""The simulated world's truth for a 3D viewer, published alike by sim_node and hil_world.

On /tf_static ``world -> odom``, the identity (the estimator starts its odom frame at the world's
origin: the keyframes stand the robot there, level, heading +x, on the floor at z = 0), and on
/tf the true base pose as ``world -> base_link_truth`` at ``tf_rate_hz``, beside the estimator's
``odom -> base_link``: a viewer draws the true robot and the estimated one in one scene.
"""
from __future__ import annotations

from tf2_msgs.msg import TFMessage

from nabi_ros.qos import TF_QOS, TF_STATIC_QOS
from nabi_ros.cdr import TransformsEncoder

WORLD_FRAME = "world"
TRUTH_FRAME = "base_link_truth"
"""tf frame of the true base pose (world -> base_link_truth), beside the estimate's base_link."""

TF_RATE_HZ = (50.0, "rate of the true base pose on /tf, world -> base_link_truth [Hz]; 0: none",
              (0.0, 1000.0))
"""The `tf_rate_hz` entry of the PARAMS table of a node that publishes it (nabi_ros.parameters)."""


class TruthTf:
    """The /tf_static and /tf publishers of the truth of `node`, whose loop calls `due` with its
    step count and then `publish` (every `step_s`; 0 Hz: never due)."""

    def __init__(self, node, rate_hz: float, step_s: float):
        self.every = max(1, round(1.0 / (rate_hz * step_s))) if rate_hz > 0.0 else 0
        self._pub = node.create_publisher(TFMessage, "/tf", TF_QOS)
        self._pub_static = node.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
        self._pub_static.publish(TransformsEncoder([(WORLD_FRAME, "odom")]).encode(
            [(0, 0)], [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0, 1.0]]))
        self._cdr = TransformsEncoder([(WORLD_FRAME, TRUTH_FRAME)])

    def due(self, step: int) -> bool:
        """Whether the loop's step `step` publishes the truth."""
        return bool(self.every) and step % self.every == 0

    def publish(self, stamp: tuple[int, int], ground_truth) -> None:
        """world -> base_link_truth stamped `stamp` (sec, nanosec) from a
        nabi_sim.core.simulation ground truth (position_world_m, orientation_world_xyzw)."""
        self._pub.publish(self._cdr.encode([stamp], [ground_truth.position_world_m.tolist()],
                                           [ground_truth.orientation_world_xyzw.tolist()]))
