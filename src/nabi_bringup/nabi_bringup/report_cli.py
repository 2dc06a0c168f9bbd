"""`scripts/nabi report BAG [--json PATH|-]`: summary metrics of a recorded run (see analysis.report).

Prints the metrics as text; `--json PATH` also writes them as JSON (`--json -` prints the JSON
instead of the text). BAG is a bag directory (metadata.yaml + .mcap) or a .mcap file.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from nabi_bringup.analysis.bag import Bag
from nabi_bringup.analysis.report import ReportOptions, build_report, format_text
from nabi_model.errors import NabiError


def _json_safe(value):
    """NaN and infinities are not JSON: they become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="nabi report", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, metavar="BAG", help="bag directory or .mcap file")
    parser.add_argument("--json", metavar="PATH", default=None, help="also write JSON here ('-': stdout, no text)")
    defaults = ReportOptions()
    parser.add_argument("--min-height", type=float, default=defaults.min_height_m, metavar="M",
                        help=f"base height under which the robot has fallen (default {defaults.min_height_m})")
    parser.add_argument("--max-tilt", type=float, default=defaults.max_tilt_rad, metavar="RAD",
                        help=f"roll or pitch past which the robot has fallen (default {defaults.max_tilt_rad})")
    parser.add_argument("--mass-kg", type=float, default=None, help="robot mass for eq 6.1 (default: the model's)")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        options = ReportOptions(min_height_m=args.min_height, max_tilt_rad=args.max_tilt, mass_kg=args.mass_kg)
    except ValueError as exc:
        parser.error(str(exc))
    try:
        report = _json_safe(build_report(Bag.open(args.bag), options))
    except (NabiError, OSError) as exc:
        print(f"nabi report: {exc}", file=sys.stderr)
        return 1
    text = json.dumps(report, indent=2)
    if args.json == "-":
        print(text)
        return 0
    print(format_text(report))
    if args.json:
        Path(args.json).write_text(text + "\n")
        print(f"JSON: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
