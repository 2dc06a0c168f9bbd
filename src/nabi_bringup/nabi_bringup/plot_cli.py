"""`scripts/nabi plot BAG [--out DIR] [--from S] [--to S]`: PNG figures of a recorded run (see
analysis.plots).

BAG is a bag directory (metadata.yaml + .mcap) or a .mcap file; the figures go to DIR
(default: `<BAG>_plots` beside the bag). Figures whose data is absent say so inside. The event
figures (knee.png, contacts.png) show a few gait cycles from the middle of the run by default,
overview.png and the others the whole run; --from/--to (seconds, the bag's stamps, as the
figures' time axes) select one window for all of them.
"""
from __future__ import annotations

import argparse
import math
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
    parser.add_argument("--from", dest="t_from", type=float, default=None, metavar="S",
                        help="window start [s, the figures' time axis]; default: the run's start")
    parser.add_argument("--to", dest="t_to", type=float, default=None, metavar="S",
                        help="window end [s]; default: the run's end")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if not 30 <= args.dpi <= 600:
        parser.error("--dpi must be in [30, 600]")
    window = None
    if args.t_from is not None or args.t_to is not None:
        window = (-math.inf if args.t_from is None else args.t_from,
                  math.inf if args.t_to is None else args.t_to)
        if math.isnan(window[0]) or math.isnan(window[1]) or not window[0] < window[1]:
            parser.error(f"--from must be before --to, got {args.t_from} and {args.t_to}")
    from nabi_bringup.analysis.plots import write_figures  # matplotlib: only once the arguments are good
    try:
        bag = Bag.open(args.bag)
        written = write_figures(bag, args.out or default_out_dir(args.bag), dpi=args.dpi, window=window)
    except (NabiError, OSError) as exc:
        print(f"nabi plot: {exc}", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
