"""`scripts/nabi plot BAG [--out DIR]`: PNG figures of a recorded run (see analysis.plots).

BAG is a bag directory (metadata.yaml + .mcap) or a .mcap file; the figures go to DIR
(default: `<BAG>_plots` beside the bag). Figures whose data is absent say so inside.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nabi_bringup.analysis.bag import Bag
from nabi_model.errors import NabiError


def default_out_dir(bag_path: Path) -> Path:
    bag_path = bag_path.expanduser().absolute()
    stem = bag_path.stem if bag_path.suffix == ".mcap" else bag_path.name
    return bag_path.parent / f"{stem}_plots"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="nabi plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, metavar="BAG", help="bag directory or .mcap file")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR", help="where the PNG files go")
    parser.add_argument("--dpi", type=int, default=110, help="resolution of the PNG files")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if not 30 <= args.dpi <= 600:
        parser.error("--dpi must be in [30, 600]")
    from nabi_bringup.analysis.plots import write_figures  # matplotlib: only once the arguments are good
    try:
        bag = Bag.open(args.bag)
        written = write_figures(bag, args.out or default_out_dir(args.bag), dpi=args.dpi)
    except (NabiError, OSError) as exc:
        print(f"nabi plot: {exc}", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
