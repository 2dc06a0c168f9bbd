"""hold_peer: a controller-like peer that holds a keyframe pose in impedance mode.

Answers every joint_states message with a JointCommand stamped with the state's stamp, which is
what the simulator's lockstep clock waits for. Used by the simulator's graph tests and its
benchmark; also handy to see the simulated robot stand without the gait controller.
"""
from __future__ import annotations

import sys

import rclpy
import rclpy.executors
from rclpy.node import Node
from sensor_msgs.msg import JointState

from nabi_model import model as nabi_model
from nabi_model.errors import NabiError
from nabi_model.names import JOINT_NAMES, KEYFRAME_NAMES
from nabi_model.robot_interface import MODE_IMPEDANCE
from nabi_msgs.msg import JointCommand
from nabi_ros import init_with_stop_signals, running
from nabi_ros.parameters import check_parameters, declare_parameters, print_help_if_asked
from nabi_ros.qos import STATE_QOS


class HoldPeer(Node):
    PARAMS = {
        # name: (default, description, range or choices) -- nabi_ros.parameters
        "keyframe": ("stand", "the keyframe of the model whose joint angles it holds", KEYFRAME_NAMES),
        "kp_nm_per_rad": (200.0, "joint stiffness of the hold [N m/rad]", (0.0, 1000.0)),
        "kd_nm_s_per_rad": (3.0, "joint damping of the hold [N m s/rad]", (0.0, 100.0)),
    }

    def __init__(self):
        super().__init__("hold_peer")
        p = declare_parameters(self, self.PARAMS)
        keyframe, kp, kd = p["keyframe"], p["kp_nm_per_rad"], p["kd_nm_s_per_rad"]
        q_goal = nabi_model.keyframe_qpos(nabi_model.load_mujoco(), keyframe)[7:13].tolist()
        n = len(JOINT_NAMES)
        self.cmd = JointCommand(name=list(JOINT_NAMES), mode=[MODE_IMPEDANCE] * n, position_rad=q_goal,
                                velocity_rad_s=[0.0] * n, effort_nm=[0.0] * n,
                                kp_nm_per_rad=[kp] * n, kd_nm_s_per_rad=[kd] * n)
        self.answered = 0
        self.pub = self.create_publisher(JointCommand, "joint_commands", STATE_QOS)
        self.create_subscription(JointState, "joint_states", self._on_state, STATE_QOS)

    def _on_state(self, msg: JointState) -> None:
        # a pure echo: the command is constant, only its stamp follows the state
        self.cmd.header.stamp = msg.header.stamp
        self.pub.publish(self.cmd)
        self.answered += 1


def main(args=None) -> int:
    if print_help_if_asked("hold_peer", HoldPeer, sys.argv if args is None else args):
        return 0
    # stopped as the nodes under nabi_ros.run_node are: a signal ends the loop, never raises
    # inside a callback
    init_with_stop_signals(args)
    node = None
    code = 0
    try:
        node = HoldPeer()
        check_parameters(node, HoldPeer.PARAMS)  # a key it does not declare: one line, exit 2
        # the same executor and loop as the gait controller (rclpy.spin with the events
        # executor does not return on shutdown in this rclpy; spin_once does)
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        executor.add_node(node)
        while running():
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except NabiError as exc:  # a parameter it does not accept or declare, named
        print(f"hold_peer: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code

if __name__ == "__main__":
    sys.exit(main())
