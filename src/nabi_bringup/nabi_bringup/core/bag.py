"""rosbag2 bag directories with MCAP storage, written from already-serialized (CDR) messages.

A bag is a directory holding `metadata.yaml` (rosbag2 bag format version 9, what Jazzy's
rosbag2 writes) and one `<name>_0.mcap` file: MCAP profile `ros2`, schemas in `ros2msg`
encoding (see `msgdefs`), channels in `cdr` encoding carrying rosbag2's `offered_qos_profiles`
and `topic_type_hash` metadata, chunks compressed with zstd, and the summary section with chunk
and message indexes that random-access readers use. The same layout rosbag2's MCAP storage
plugin writes, so `ros2 bag`, rosbags and Foxglove open it.

Timestamps are nanoseconds: `log_time` is when the recorder received the message (system
clock), `publish_time` when it was published where the recorder knows that, else the receive
time as the MCAP specification asks. Header stamps stay inside the message payload.

`close()` must run for a complete file; it is idempotent, and writes `metadata.yaml` last,
through a temporary file and a rename, so a bag directory that has one is whole.

Plain Python (mcap, yaml); no ROS import.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from nabi_model.errors import NabiError

BAG_FORMAT_VERSION = 9
ROS_DISTRO = "jazzy"
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}  # rmw's "infinite" as rosbag2 writes it


class BagError(NabiError):
    """The bag cannot be created or written."""


def qos_profile_dict(reliability: str = "reliable", durability: str = "volatile",
                     history: str = "keep_last", depth: int = 10) -> dict:
    """One offered QoS profile in bag format 9 (names in lower case, durations as sec/nsec)."""
    for value, allowed in ((reliability, ("reliable", "best_effort", "system_default", "unknown")),
                           (durability, ("volatile", "transient_local", "system_default", "unknown")),
                           (history, ("keep_last", "keep_all", "system_default", "unknown"))):
        if value not in allowed:
            raise ValueError(f"QoS value {value!r} is not one of {allowed}")
    return {"history": history, "depth": int(depth), "reliability": reliability,
            "durability": durability, "deadline": dict(INFINITE_DURATION),
            "lifespan": dict(INFINITE_DURATION), "liveliness": "automatic",
            "liveliness_lease_duration": dict(INFINITE_DURATION),
            "avoid_ros_namespace_conventions": False}


@dataclass
class TopicRecord:
    name: str
    type_name: str
    channel_id: int
    qos_profiles: list[dict]
    type_hash: str
    count: int = 0


class BagWriter:
    """Writes one bag directory. Not thread-safe: feed it from one thread (the recorder's writer).

    path: the bag directory; it must not exist, or be empty.
    chunk_size_bytes: uncompressed size at which a chunk is compressed and written.
    """

    def __init__(self, path: str | os.PathLike, chunk_size_bytes: int = 1 << 20,
                 compression: str = "zstd"):
        if not 1 << 10 <= chunk_size_bytes <= 1 << 30:
            raise ValueError(f"chunk_size_bytes must be in [1 KiB, 1 GiB], got {chunk_size_bytes}")
        if compression not in ("zstd", "lz4", "none"):
            raise ValueError(f"compression must be zstd, lz4 or none, got {compression!r}")
        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f"bag directory {self.path} already exists and is not empty; "
                           "choose a new one (a bag is never appended to)")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f"cannot create bag directory {self.path}: {exc}") from exc
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        self._stream = open(self.mcap_path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._stream, chunk_size=chunk_size_bytes,
                              compression={"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                                           "none": CompressionType.NONE}[compression])
        self._writer.start(profile="ros2", library="nabi_bringup recorder (mcap python)")
        self.topics: dict[str, TopicRecord] = {}
        self._schemas: dict[str, int] = {}
        self._by_channel: dict[int, TopicRecord] = {}
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self.closed = False

    def add_topic(self, name: str, type_name: str, schema_text: str,
                  qos_profiles: list[dict] | None = None, type_hash: str = "") -> int:
        """Register a topic (once); returns the channel id to pass to write()."""
        if name in self.topics:
            known = self.topics[name]
            if known.type_name != type_name:
                raise BagError(f"topic {name} is already recorded as {known.type_name}, not {type_name}")
            return known.channel_id
        qos_profiles = list(qos_profiles or [])
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg", data=schema_text.encode())
        channel_id = self._writer.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": yaml.safe_dump(qos_profiles, sort_keys=False) if qos_profiles else "",
                      "topic_type_hash": type_hash})
        self.topics[name] = TopicRecord(name, type_name, channel_id, qos_profiles, type_hash)
        self._by_channel = {t.channel_id: t for t in self.topics.values()}
        return channel_id

    def write(self, channel_id: int, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Append one serialized message."""
        self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, data=data,
                                 publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
                                 sequence=sequence)
        self._by_channel[channel_id].count += 1
        if self.first_ns is None or log_time_ns < self.first_ns:
            self.first_ns = log_time_ns
        if self.last_ns is None or log_time_ns > self.last_ns:
            self.last_ns = log_time_ns

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def metadata(self, custom_data: dict[str, str] | None = None) -> dict:
        """The bag's metadata.yaml content (rosbag2 format version 9)."""
        start = self.first_ns or 0
        duration = (self.last_ns - self.first_ns) if self.first_ns is not None else 0
        count = self.message_count
        return {"rosbag2_bagfile_information": {
            "version": BAG_FORMAT_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type_name, "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos_profiles,
                                    "type_description_hash": t.type_hash},
                 "message_count": t.count}
                for t in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.mcap_path.name],
            "files": [{"path": self.mcap_path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": dict(custom_data) if custom_data else None,
            "ros_distro": ROS_DISTRO,
        }}

    def close(self, custom_data: dict[str, str] | None = None) -> None:
        """Finish the MCAP file (summary, footer) and write metadata.yaml. Safe to call twice."""
        if self.closed:
            return
        self.closed = True
        metadata = self.metadata(custom_data)
        text = yaml.safe_dump(metadata, sort_keys=False)
        try:
            self._writer.add_metadata("rosbag2", {"serialized_metadata": text, "ROS_DISTRO": ROS_DISTRO})
            self._writer.finish()
        finally:
            self._stream.close()
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(text)
        tmp.replace(self.path / "metadata.yaml")
