"""Reading a recorded bag (rosbag2 directory or a lone .mcap file) into numpy time series.

Readers are the `mcap` library and `mcap_ros2`'s decoder (the message definitions come from
the schemas in the file, so no ROS installation is needed). Times:
- `t_s` of a series is the message's header stamp (simulated time in the simulator graph), the
  clock of the data;
- messages without a header (geometry_msgs/Twist on cmd_vel) get the header-stamp time at which
  they were received: their receive (log) time mapped through the (receive time, stamp) pairs
  of a stamped reference topic (`/clock` or joint_states).
Topic names are found relative to the graph's namespace, detected from where `joint_states`
lives (so a bag of `scripts/nabi sim --namespace NS` reads like any other).

Plain Python (numpy, mcap); no ROS import.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from nabi_model.errors import NabiError
from nabi_model.stamps import stamp_pair_s, stamp_s


class BagReadError(NabiError):
    """The bag is missing, unreadable, or not a bag."""


def mcap_files(path: str | Path) -> list[Path]:
    path = Path(path)
    if path.is_file() and path.suffix == ".mcap":
        return [path]
    if not path.is_dir():
        raise BagReadError(f"{path}: no such bag directory or .mcap file")
    metadata = path / "metadata.yaml"
    if metadata.exists():
        try:
            info = yaml.safe_load(metadata.read_text())["rosbag2_bagfile_information"]
            files = [path / Path(p).name for p in info["relative_file_paths"]]
        except (KeyError, TypeError, yaml.YAMLError) as exc:
            raise BagReadError(f"{metadata}: not rosbag2 metadata ({exc})") from exc
        if info.get("storage_identifier") != "mcap":
            raise BagReadError(f"{path}: storage {info.get('storage_identifier')!r}; only mcap is read here")
    else:
        files = sorted(path.glob("*.mcap"))
    if not files or not all(f.exists() for f in files):
        raise BagReadError(f"{path}: no .mcap file found")
    return files


def _stamp_offset(schema_text: str) -> bool:
    """True when the message starts with a Header or a Time (its stamp is the first 8 bytes)."""
    for line in schema_text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if len(tokens) < 2 or "=" in tokens[1]:
            continue
        return tokens[0] in ("std_msgs/Header", "Header", "std_msgs/msg/Header",
                             "builtin_interfaces/Time", "builtin_interfaces/msg/Time")
    return False


@dataclass
class TopicTimes:
    """Receive times and, where the message has one, header stamps, of every message of a topic."""
    name: str
    type_name: str
    log_ns: np.ndarray
    stamp_s: np.ndarray | None


@dataclass
class Bag:
    """What is in a bag: topics, their types and counts; timing of every message (no decoding)."""
    path: Path
    files: list[Path]
    types: dict[str, str]
    counts: dict[str, int]
    times: dict[str, TopicTimes] = field(default_factory=dict)
    namespace: str = ""

    @classmethod
    def open(cls, path: str | Path) -> Bag:
        files = mcap_files(path)
        types: dict[str, str] = {}
        counts: dict[str, int] = {}
        log: dict[str, list[int]] = {}
        stamps: dict[str, list[float]] = {}
        for file in files:
            with open(file, "rb") as stream:
                try:
                    reader = make_reader(stream)
                    has_stamp: dict[int, bool] = {}
                    for schema, channel, message in reader.iter_messages(log_time_order=False):
                        topic = channel.topic
                        if channel.id not in has_stamp:
                            types[topic] = schema.name if schema else ""
                            has_stamp[channel.id] = bool(schema) and _stamp_offset(schema.data.decode())
                        counts[topic] = counts.get(topic, 0) + 1
                        log.setdefault(topic, []).append(message.log_time)
                        if has_stamp[channel.id]:
                            stamp = math.nan
                            if len(message.data) >= 12:
                                fmt = "<iI" if message.data[1] == 1 else ">iI"
                                stamp = stamp_pair_s(struct.unpack_from(fmt, message.data, 4))
                            stamps.setdefault(topic, []).append(stamp)
                except Exception as exc:  # the mcap library raises several kinds on a bad file
                    raise BagReadError(f"{file}: unreadable MCAP ({type(exc).__name__}: {exc})") from exc
        bag = cls(Path(path), files, types, counts)
        for topic in types:
            order = np.argsort(np.asarray(log[topic]), kind="stable")
            stamp = np.asarray(stamps[topic])[order] if topic in stamps else None
            bag.times[topic] = TopicTimes(topic, types[topic], np.asarray(log[topic], dtype=np.int64)[order], stamp)
        js = sorted(t for t in types if t == "/joint_states" or t.endswith("/joint_states"))
        if js:
            bag.namespace = js[0][: -len("/joint_states")]
        return bag

    def topic(self, relative: str) -> str | None:
        """The full name of a graph topic ('joint_states', 'sim/ground_truth') in this bag."""
        name = relative if relative.startswith("/") else f"{self.namespace}/{relative}"
        return name if name in self.types else None

    def read(self, relatives: list[str]) -> dict[str, list[tuple[int, object]]]:
        """Decode every message of these topics, in one pass: relative name -> [(log ns, msg)]."""
        wanted = {self.topic(r): r for r in relatives if self.topic(r)}
        out: dict[str, list[tuple[int, object]]] = {r: [] for r in relatives}
        for file in self.files:
            with open(file, "rb") as stream:
                reader = make_reader(stream, decoder_factories=[DecoderFactory()])
                for _, channel, message, decoded in reader.iter_decoded_messages(
                        topics=list(wanted), log_time_order=True):
                    out[wanted[channel.topic]].append((message.log_time, decoded))
        return out

    def clock_map(self):
        """A function mapping receive times [ns] to header-stamp time [s], or None."""
        for relative in ("clock", "joint_states", "sim/ground_truth", "imu/data"):
            name = self.topic(relative)
            times = self.times.get(name) if name else None
            if times is not None and times.stamp_s is not None and len(times.log_ns) >= 2:
                log_s, stamp = times.log_ns * 1e-9, times.stamp_s
                keep = np.concatenate(([True], np.diff(stamp) > 0))  # monotone pairs only
                log_s, stamp = log_s[keep], stamp[keep]
                if len(log_s) >= 2:
                    return lambda log_ns, x=log_s, y=stamp: np.interp(np.asarray(log_ns) * 1e-9, x, y)
        return None


# --- series: one dataclass of arrays per message kind --------------------------------------

@dataclass
class JointSeries:
    """sensor_msgs/JointState: position [rad], velocity [rad/s], effort [N m], shape (N, joints)."""
    t_s: np.ndarray
    names: list[str]
    position_rad: np.ndarray
    velocity_rad_s: np.ndarray
    effort_nm: np.ndarray

    def column(self, name: str) -> int:
        return self.names.index(name)


@dataclass
class OdomSeries:
    """nav_msgs/Odometry: p (N, 3) [m] and q (N, 4) xyzw of base_link in the parent frame;
    v, w (N, 3) twist of base_link in its own frame [m/s, rad/s]."""
    t_s: np.ndarray
    p_m: np.ndarray
    q_xyzw: np.ndarray
    v_B_m_s: np.ndarray
    w_B_rad_s: np.ndarray


@dataclass
class StatusSeries:
    """nabi_msgs/ActuatorStatus: current [A], torque_enable codes, shape (N, joints)."""
    t_s: np.ndarray
    names: list[str]
    current_a: np.ndarray
    torque_enable: np.ndarray


@dataclass
class ContactSeries:
    """nabi_msgs/FootContact: in_contact (N, feet) bool, normal force [N]."""
    t_s: np.ndarray
    names: list[str]
    in_contact: np.ndarray
    normal_force_n: np.ndarray


@dataclass
class GaitSeries:
    """nabi_msgs/GaitState: gait and phase names, events, and the command in use (N, 2)."""
    t_s: np.ndarray
    gait: list[str]
    phase: list[str]
    last_event: list[str]
    last_event_t_s: np.ndarray
    cmd: np.ndarray  # columns: linear.x [m/s], angular.z [rad/s]


@dataclass
class CommandSeries:
    """A velocity command stream: linear.x [m/s] and angular.z [rad/s] at t_s."""
    t_s: np.ndarray
    linear_x_m_s: np.ndarray
    angular_z_rad_s: np.ndarray


def _matrix(rows: list, width: int) -> np.ndarray:
    out = np.full((len(rows), width), np.nan)
    for i, row in enumerate(rows):
        row = list(row)[:width]
        out[i, : len(row)] = row
    return out


def joint_series(msgs) -> JointSeries | None:
    if not msgs:
        return None
    names = list(msgs[0][1].name)
    n = len(names)
    return JointSeries(np.array([stamp_s(m.header.stamp) for _, m in msgs]), names,
                       _matrix([m.position for _, m in msgs], n), _matrix([m.velocity for _, m in msgs], n),
                       _matrix([m.effort for _, m in msgs], n))


def odom_series(msgs) -> OdomSeries | None:
    if not msgs:
        return None
    pose = [m.pose.pose for _, m in msgs]
    twist = [m.twist.twist for _, m in msgs]
    return OdomSeries(np.array([stamp_s(m.header.stamp) for _, m in msgs]),
                      np.array([[p.position.x, p.position.y, p.position.z] for p in pose]),
                      np.array([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w] for p in pose]),
                      np.array([[t.linear.x, t.linear.y, t.linear.z] for t in twist]),
                      np.array([[t.angular.x, t.angular.y, t.angular.z] for t in twist]))


def status_series(msgs) -> StatusSeries | None:
    if not msgs:
        return None
    names = list(msgs[0][1].name)
    return StatusSeries(np.array([stamp_s(m.header.stamp) for _, m in msgs]), names,
                        _matrix([m.current_a for _, m in msgs], len(names)),
                        _matrix([list(m.torque_enable) for _, m in msgs], len(names)))


def contact_series(msgs) -> ContactSeries | None:
    if not msgs:
        return None
    names = list(msgs[0][1].name)
    return ContactSeries(np.array([stamp_s(m.header.stamp) for _, m in msgs]), names,
                         _matrix([[float(c) for c in m.in_contact] for _, m in msgs], len(names)) > 0.5,
                         _matrix([m.normal_force_n for _, m in msgs], len(names)))


def gait_series(msgs) -> GaitSeries | None:
    if not msgs:
        return None
    return GaitSeries(np.array([stamp_s(m.header.stamp) for _, m in msgs]),
                      [m.gait for _, m in msgs], [m.phase for _, m in msgs],
                      [m.last_event for _, m in msgs],
                      np.array([stamp_s(m.last_event_stamp) for _, m in msgs]),
                      np.array([[m.cmd_vel.linear.x, m.cmd_vel.angular.z] for _, m in msgs]))


def command_series(msgs, clock_map) -> CommandSeries | None:
    """Twist or TwistStamped messages; unstamped ones are placed through clock_map."""
    if not msgs:
        return None
    if hasattr(msgs[0][1], "header"):
        t = np.array([stamp_s(m.header.stamp) for _, m in msgs])
        twists = [m.twist for _, m in msgs]
    else:
        log_ns = np.array([log for log, _ in msgs], dtype=np.int64)
        t = clock_map(log_ns) if clock_map is not None else (log_ns - log_ns[0]) * 1e-9
        twists = [m for _, m in msgs]
    return CommandSeries(t, np.array([w.linear.x for w in twists]), np.array([w.angular.z for w in twists]))
