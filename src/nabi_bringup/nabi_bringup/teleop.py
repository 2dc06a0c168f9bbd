"""teleop: keyboard teleop in the terminal, publishing the velocity command on `cmd_vel`.

`scripts/nabi teleop [--namespace NS] [--rate-hz R] [--max-linear M/S] [--max-angular RAD/S]
[--stamped]`, or `ros2 run nabi_bringup teleop --ros-args ...` (the options are ROS parameters).

The terminal is put in raw mode (termios/tty) and restored on every way out. The key bindings
are listed on screen; the logic is `core.teleop.KeyTeleop` (pure, tested alone). Keys are
polled without blocking by a 100 Hz timer; another timer publishes the current command,
clamped to the limits, at `rate_hz` as geometry_msgs/Twist on `cmd_vel` (or, with `stamped`,
TwistStamped on `cmd_vel_stamped`), so the gait controller's command timeout sees a live
stream. Gait keys call `gait/set` (nabi_msgs/srv/SetGait) asynchronously and show the answer.
Quitting (q, Ctrl-C, Ctrl-D, SIGTERM) publishes a zero command before exiting.
"""
from __future__ import annotations

import argparse
import os
import select
import signal
import sys
import termios
import tty

import rclpy
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from nabi_bringup.core.teleop import KeyDecoder, KeyTeleop, TeleopLimits
from nabi_model.errors import NabiError
from nabi_msgs.srv import SetGait
from nabi_ros.parameters import check_parameters, declare_parameters, parameters_text
from nabi_ros.qos import DEFAULT_QOS

KEY_POLL_PERIOD_S = 0.01


class Screen:
    """Writes to the raw-mode terminal: help once, then one status line rewritten in place."""

    def __init__(self, fd: int):
        self.fd = fd

    def write(self, text: str) -> None:
        os.write(self.fd, text.encode())

    def lines(self, lines: list[str]) -> None:
        self.write("".join(f"{line}\r\n" for line in lines))

    def status(self, text: str) -> None:
        self.write(f"\r\x1b[K{text}")


class TeleopNode(Node):
    PARAMS = {
        # name: (default, description, range or choices) -- nabi_ros.parameters
        "rate_hz": (20.0, "cmd_vel publish rate [Hz]", (1.0, 200.0)),
        "max_linear_m_s": (0.5, "largest forward/backward speed command [m/s]", (0.01, 5.0)),
        "max_angular_rad_s": (1.0, "largest yaw rate command [rad/s]", (0.01, 10.0)),
        "linear_step_m_s": (0.05, "speed change per key press [m/s]", (0.001, 5.0)),
        "angular_step_rad_s": (0.1, "yaw rate change per key press [rad/s]", (0.001, 10.0)),
        "stamped": (False, "publish TwistStamped on cmd_vel_stamped instead of Twist on cmd_vel", None),
    }

    def __init__(self, input_fd: int, screen: Screen):
        super().__init__("teleop")
        p = declare_parameters(self, self.PARAMS)
        self.keys = KeyTeleop(TeleopLimits(p["max_linear_m_s"], p["max_angular_rad_s"],
                                           p["linear_step_m_s"], p["angular_step_rad_s"]))
        self.stamped = bool(p["stamped"])
        if self.stamped:
            self.pub = self.create_publisher(TwistStamped, "cmd_vel_stamped", DEFAULT_QOS)
        else:
            self.pub = self.create_publisher(Twist, "cmd_vel", DEFAULT_QOS)
        self.gait_client = self.create_client(SetGait, "gait/set")
        self.input_fd = input_fd
        self.screen = screen
        self.decoder = KeyDecoder()
        self.done = False
        self.note = ""
        self.create_timer(KEY_POLL_PERIOD_S, self.poll_keys)
        self.create_timer(1.0 / p["rate_hz"], self.publish_command)
        topic = "cmd_vel_stamped" if self.stamped else "cmd_vel"
        screen.lines(self.keys.help_lines()[:1] + [f"  topic: {self.resolve_topic_name(topic)} "
                                                   f"at {p['rate_hz']:g} Hz"] + self.keys.help_lines()[1:])
        self.show()

    # --- timers ---------------------------------------------------------------------------
    def poll_keys(self) -> None:
        """Read what the terminal has, without blocking, and apply each key."""
        ready, _, _ = select.select([self.input_fd], [], [], 0.0)
        if not ready:
            keys = self.decoder.flush()
        else:
            data = os.read(self.input_fd, 256)
            if not data:  # end of input: the terminal went away
                keys = ["ctrl-d"]
            else:
                keys = self.decoder.feed(data)
        for key in keys:
            result = self.keys.press(key)
            if result.gait is not None:
                self.request_gait(result.gait)
            if result.quit:
                self.done = True
            if result.action:
                self.show()

    def publish_command(self) -> None:
        c = self.keys.command
        twist = Twist()
        twist.linear.x, twist.angular.z = c.linear_x_m_s, c.angular_z_rad_s
        if self.stamped:
            msg = TwistStamped(twist=twist)
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = "base_link"
            self.pub.publish(msg)
        else:
            self.pub.publish(twist)

    # --- gait switching -----------------------------------------------------------------------
    def request_gait(self, gait: str) -> None:
        if not self.gait_client.service_is_ready():
            self.note = f"gait/set not available: is the gait controller running? ({gait} not sent)"
            return
        self.note = f"asking for {gait} ..."
        future = self.gait_client.call_async(SetGait.Request(gait=gait))
        future.add_done_callback(lambda f, gait=gait: self._on_gait_answer(gait, f))

    def _on_gait_answer(self, gait: str, future) -> None:
        try:
            response = future.result()
            self.note = f"{gait}: {'ok' if response.success else 'refused'}: {response.message}"
        except Exception as exc:  # noqa: BLE001 - shown to the user, never fatal
            self.note = f"{gait}: call failed: {exc}"
        self.show()

    def show(self) -> None:
        c = self.keys.command
        self.screen.status(f"linear.x {c.linear_x_m_s:+.2f} m/s  angular.z {c.angular_z_rad_s:+.2f} rad/s"
                           + (f"  | {self.note}" if self.note else ""))

    def stop(self) -> None:
        """Zero the command and send it once more (the last word is always 'stop')."""
        self.keys.press("x")
        self.publish_command()


def ros_arguments(argv: list[str]) -> list[str]:
    """Our options as ROS arguments, followed by any --ros-args given directly."""
    if "--ros-args" in argv:
        split = argv.index("--ros-args")
        ours, passthrough = argv[:split], argv[split + 1:]
    else:
        ours, passthrough = argv, []
    parser = argparse.ArgumentParser(prog="nabi teleop", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="ROS " + parameters_text(TeleopNode.PARAMS))
    parser.add_argument("--namespace", default="", help="ROS namespace of the graph")
    parser.add_argument("--rate-hz", type=float, help="cmd_vel publish rate [Hz] (default 20)")
    parser.add_argument("--max-linear", type=float, metavar="M_PER_S", help="speed limit (default 0.5)")
    parser.add_argument("--max-angular", type=float, metavar="RAD_PER_S", help="yaw rate limit (default 1.0)")
    parser.add_argument("--stamped", action="store_true", help="TwistStamped on cmd_vel_stamped")
    args = parser.parse_args(ours)
    out = []
    if args.namespace.strip("/"):
        out += ["-r", f"__ns:=/{args.namespace.strip('/')}"]
    for value, name in ((args.rate_hz, "rate_hz"), (args.max_linear, "max_linear_m_s"),
                        (args.max_angular, "max_angular_rad_s")):
        if value is not None:
            out += ["-p", f"{name}:={float(value)}"]
    if args.stamped:
        out += ["-p", "stamped:=true"]
    return ["--ros-args", *out, *passthrough] if out or passthrough else []


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ros_args = ros_arguments(argv)
    fd = sys.stdin.fileno()
    if not os.isatty(fd):
        print("teleop: standard input is not a terminal; run it in one", file=sys.stderr)
        return 2
    out_fd = sys.stdout.fileno() if os.isatty(sys.stdout.fileno()) else fd
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))  # from kill: raw mode reads Ctrl-C as a key
    rclpy.init(args=["teleop", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    saved = termios.tcgetattr(fd)
    node = None
    code = 0
    try:
        tty.setraw(fd, termios.TCSANOW)
        node = TeleopNode(fd, Screen(out_fd))
        check_parameters(node, TeleopNode.PARAMS)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not node.done and not stop:
            executor.spin_once(timeout_sec=0.05)
        node.stop()
        executor.spin_once(timeout_sec=0.05)  # let the last message go out
    except (NabiError, ValueError, ParameterException, NameValidationException) as exc:
        code = 2
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)  # before printing, so the text reads right
        print(f"teleop: {exc}", file=sys.stderr)
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        if node is not None:
            os.write(out_fd, b"\r\nteleop: stopped (zero command sent)\r\n")
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
