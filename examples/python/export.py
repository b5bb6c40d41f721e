"""Export a run: the replay page (report.html, opens offline in a browser) and an MCAP file
for Foxglove.

    python examples/python/export.py [SCENARIO] [--out DIR] [--duration S]
"""

from __future__ import annotations

import argparse
import os

import omnidrive as od

p = argparse.ArgumentParser(description="Simulate a scenario and export it as HTML and MCAP.")
p.add_argument("scenario", nargs="?", default="demo", help="a TOML path or a shipped scenario's name")
p.add_argument("--out", default="omnidrive-export", help="the folder to write to")
p.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
args = p.parse_args()

overrides = {} if args.duration is None else {"sim.duration": args.duration}
result = od.simulate(od.apply_overrides(args.scenario, overrides))
os.makedirs(args.out, exist_ok=True)
for name, write in (("report.html", result.to_html), ("run.mcap", result.to_mcap)):
    path = os.path.join(args.out, name)
    write(path)
    print(f"{path}: {os.path.getsize(path)} bytes")
