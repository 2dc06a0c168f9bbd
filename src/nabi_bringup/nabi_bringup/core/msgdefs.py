"""ROS 2 message definitions as MCAP `ros2msg` schemas, found in the installed share directories.

A `ros2msg` schema is the type's own `.msg` text followed by the `.msg` text of every type it
uses, each behind a separator line and `MSG: <package>/msg/<Type>` (the layout rosbag2's MCAP
storage writes and the MCAP, rosbags and Foxglove readers parse). The `.msg` files are installed
as `<prefix>/share/<package>/msg/<Type>.msg` for every prefix on AMENT_PREFIX_PATH; the nested
types are listed by the type description (`<Type>.json`) rosidl installs beside it, or, where
that file is absent, by parsing the field types of the `.msg` text.

Plain Python; no ROS import (the recorder node hands in type names, this module returns text).
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

from nabi_model.errors import NabiError

SEPARATOR = "=" * 80
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring", "time", "duration"})


class MessageDefinitionError(NabiError):
    """The definition of a message type cannot be found or read."""


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """'sensor_msgs/msg/JointState' (or 'sensor_msgs/JointState') -> ('sensor_msgs', 'msg', 'JointState')."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise MessageDefinitionError(f"not a ROS 2 message type name: {type_name!r}")
    return parts[0], parts[1], parts[2]


def full_type_name(type_name: str) -> str:
    return "/".join(split_type_name(type_name))


class MessageDefinitions:
    """Looks message definitions up under the share directories of `prefixes` (cached)."""

    def __init__(self, prefixes: list[str | os.PathLike] | None = None):
        if prefixes is None:
            prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
        self.prefixes = [Path(p) for p in prefixes]
        self._cache: dict[str, str] = {}

    def _file(self, type_name: str, suffix: str) -> Path | None:
        package, kind, name = split_type_name(type_name)
        for prefix in self.prefixes:
            path = prefix / "share" / package / kind / f"{name}{suffix}"
            if path.is_file():
                return path
        return None

    def msg_text(self, type_name: str) -> str:
        path = self._file(type_name, ".msg")
        if path is None:
            raise MessageDefinitionError(
                f"no .msg file for {full_type_name(type_name)} under share/ of "
                f"{', '.join(map(str, self.prefixes)) or 'no prefix (AMENT_PREFIX_PATH is empty)'}")
        return path.read_text()

    def dependencies(self, type_name: str) -> list[str]:
        """Every type `type_name` uses, directly or not, in full form, sorted, without itself."""
        description = self._file(type_name, ".json")
        if description is not None:
            try:
                refs = json.loads(description.read_text())["type_description_msg"]["referenced_type_descriptions"]
                return sorted({r["type_name"] for r in refs})
            except (KeyError, TypeError, ValueError):
                pass  # an older or foreign layout: fall back to parsing the .msg text
        found: set[str] = set()
        todo = [full_type_name(type_name)]
        while todo:
            current = todo.pop()
            for dep in field_types(self.msg_text(current), split_type_name(current)[0]):
                if dep not in found:
                    found.add(dep)
                    todo.append(dep)
        found.discard(full_type_name(type_name))
        return sorted(found)

    def type_hash(self, type_name: str) -> str:
        """The RIHS01 type description hash rosidl installed for the type, '' if none."""
        description = self._file(type_name, ".json")
        if description is None:
            return ""
        try:
            hashes = json.loads(description.read_text())["type_hashes"]
        except (KeyError, TypeError, ValueError):
            return ""
        name = full_type_name(type_name)
        return next((h["hash_string"] for h in hashes if h.get("type_name") == name), "")

    def schema_text(self, type_name: str) -> str:
        """The full ros2msg schema of `type_name`."""
        name = full_type_name(type_name)
        if name not in self._cache:
            parts = [self.msg_text(name).rstrip("\n")]
            for dep in self.dependencies(name):
                parts.append(f"{SEPARATOR}\nMSG: {dep}\n{self.msg_text(dep).rstrip(chr(10))}")
            self._cache[name] = "\n".join(parts) + "\n"
        return self._cache[name]


def field_types(msg_text: str, package: str) -> list[str]:
    """Non-primitive field types of one .msg text, in full form (constants are skipped)."""
    out = []
    for line in msg_text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if len(tokens) < 2 or "=" in tokens[1]:
            continue  # blank, comment or constant ("uint8 TORQUE_ON=1")
        base = re.sub(r"(<=\d+)?(\[[^\]]*\])?$", "", tokens[0])  # "string<=8", "float64[3]"
        if base in PRIMITIVES:
            continue
        if "/" not in base:
            base = "std_msgs/Header" if base == "Header" else f"{package}/{base}"
        out.append(full_type_name(base))
    return out
