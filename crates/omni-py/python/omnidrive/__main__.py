"""The omnidrive command line: ``omnidrive figures``, ``omnidrive simulate``, ``omnidrive tables``
(also ``python -m omnidrive ...``)."""

from __future__ import annotations

import argparse
import json
import os
import sys

from . import __version__, _sim
from .errors import OmniError

DESCRIPTION = "Analysis, simulation and plots for robots with omnidirectional wheels."


def _parser() -> argparse.ArgumentParser:
    fmt = argparse.ArgumentDefaultsHelpFormatter
    parser = argparse.ArgumentParser(prog="omnidrive", description=DESCRIPTION, formatter_class=fmt)
    parser.add_argument("--version", action="version", version=f"omnidrive {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    f = sub.add_parser("figures", help="write the paper's Fig. 4, 9 and 10 as PNG files (needs matplotlib)",
                       description="Write the paper's Fig. 4, 9 and 10 as PNG files (needs matplotlib).",
                       formatter_class=fmt)
    f.add_argument("--out", default="omnidrive-figures", metavar="DIR", help="directory to write the figures to")
    s = sub.add_parser("simulate", help="run a scenario, write its summary, plots and replay page",
                       description="Run a scenario and write summary.json, report.html and, with matplotlib, "
                       "its plots (path, wheel speeds, slip, forces). Nothing is written if the run fails.",
                       formatter_class=fmt)
    s.add_argument("scenario", nargs="?", default=None, help="TOML scenario file (default: the built-in demo)")
    s.add_argument("--out", default="omnidrive-out", metavar="DIR", help="directory to write the results to")
    s.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    sub.add_parser("tables", help="print the log columns, summary keys, fault bits and step fields as Markdown",
                   description="Print the documentation tables as Markdown.", formatter_class=fmt)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "tables":
            from .tables import markdown

            print(markdown())
        elif args.command == "figures":
            from .plot import save_paper_figures

            for path in save_paper_figures(args.out):
                print(path)
        else:
            result = _sim.simulate(args.scenario)  # first: a failed run leaves no directory
            for k, v in result.summary.items():
                print(f"{k:<34} {v}")
            os.makedirs(args.out, exist_ok=True)
            summary = os.path.join(args.out, "summary.json")
            with open(summary, "w") as fh:
                json.dump(_sim._finite_or_none(result.summary), fh, indent=2)
            print(summary)
            report = os.path.join(args.out, "report.html")
            result.to_html(report)
            print(report)
            if not args.no_plots:
                try:
                    from .plot import save_run

                    for path in save_run(result, args.out):
                        print(path)
                except ImportError as e:
                    print(f"omnidrive: plots skipped: {e}", file=sys.stderr)
    except ImportError as e:
        print(f"omnidrive: {e}", file=sys.stderr)
        return 2
    except (OmniError, OSError) as e:
        print(f"omnidrive: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
