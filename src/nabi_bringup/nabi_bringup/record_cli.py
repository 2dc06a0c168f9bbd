"""`scripts/nabi record DIR [--topics T ...] [--duration S] [--namespace NS]`: run the recorder.

Records into the new bag directory DIR (rosbag2 layout, MCAP storage: see `recorder`) every
topic of the graph, or only those given, until Ctrl-C (or SIGTERM), or for `--duration` seconds
of wall time. Parameters not given here come from nabi_bringup's config/recorder.yaml.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from nabi_bringup.start_sim import default_config_dir, namespace_arg


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="nabi record", description=__doc__.split("\n\n")[0])
    parser.add_argument("dir", metavar="DIR", help="bag directory to create (must not exist, or be empty)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", default=None,
                        help="topics to record (default: every topic, including ones that appear later)")
    parser.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                        help="stop after this much wall time (default: until Ctrl-C)")
    parser.add_argument("--namespace", type=namespace_arg, default="",
                        help="namespace in which relative topic names resolve")
    parser.add_argument("--config-dir", type=Path, default=None, help="directory holding recorder.yaml")
    args = parser.parse_args(argv)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        parser.error("--duration must be a positive number of seconds")
    for topic in args.topics or []:
        if not topic or any(c in topic for c in " ,[]'\""):
            parser.error(f"--topics: {topic!r} is not a topic name")
    return args


def ros_arguments(args: argparse.Namespace) -> list[str]:
    out = ["--ros-args"]
    if args.namespace:
        out += ["-r", f"__ns:={args.namespace}"]
    config = (args.config_dir or default_config_dir()) / "recorder.yaml"
    if config.exists():
        out += ["--params-file", str(config)]
    out += ["-p", f"output_dir:={Path(args.dir).expanduser().absolute()}"]
    if args.topics:
        out += ["-p", f"topics:=[{', '.join(args.topics)}]"]
    if args.duration is not None:
        out += ["-p", f"duration_s:={float(args.duration)}"]
    return out


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from nabi_bringup import recorder
    return recorder.main(["nabi_record", *ros_arguments(args)])


if __name__ == "__main__":
    sys.exit(main())
