"""``python -m omnidrive figures --out DIR`` and ``python -m omnidrive simulate [SCENARIO] --out DIR``
(plots, ``summary.json`` and the replay page ``report.html``)."""

from __future__ import annotations

import argparse
import json
import os
import sys

from . import _sim, plot
from .errors import OmniError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="omnidrive", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    f = sub.add_parser("figures", help="write the paper's Fig. 4, 9 and 10 as PNG")
    f.add_argument("--out", default="omnidrive-figures")
    s = sub.add_parser("simulate", help="run a scenario (default: the demo), write its plots, summary and report.html")
    s.add_argument("scenario", nargs="?")
    s.add_argument("--out", default="omnidrive-out")
    args = parser.parse_args(argv)
    try:
        os.makedirs(args.out, exist_ok=True)
        if args.command == "figures":
            for name, make in (("fig4.png", plot.fig4), ("fig9.png", plot.fig9), ("fig10.png", plot.fig10)):
                make(path=os.path.join(args.out, name))
                print(os.path.join(args.out, name))
        else:
            result = _sim.simulate(args.scenario)
            for k, v in result.summary.items():
                print(f"{k:<28} {v}")
            with open(os.path.join(args.out, "summary.json"), "w") as fh:
                json.dump(result.summary, fh, indent=2)
            for path in plot.run(result, args.out):
                print(path)
            report = os.path.join(args.out, "report.html")
            result.to_html(report)
            print(report)
    except OmniError as e:
        print(f"omnidrive: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
