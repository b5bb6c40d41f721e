"""A parameter sweep into a table: the demo's tracking error, slip and energy over a grid of
floor friction and robot mass, all variants in parallel.

    python examples/python/sweep.py [--duration S] [--csv OUT.csv]
"""

from __future__ import annotations

import argparse
import csv
import sys

import omnidrive as od

p = argparse.ArgumentParser(description="Sweep floor friction and mass over the demo.")
p.add_argument("--duration", type=float, default=6.0, help="simulated seconds per variant")
p.add_argument("--csv", default=None, help="also write the table as CSV")
args = p.parse_args()

base = od.apply_overrides("demo", {"sim.duration": args.duration})
grid = {"floor.mu": [0.3, 0.6, 1.0], "robot.mass": [2.0, 3.0]}
results = od.simulate_batch(base, grid=grid)  # every core; the interpreter is released

columns = ["floor.mu", "robot.mass", "tracking_rms", "slip_events", "energy_j"]
rows = []
for r in results:
    s = r.summary
    rows.append([r.scenario["floor"]["mu"], r.scenario["robot"]["mass"], s["tracking_rms"], s["slip_events"], s["energy_j"]])

print("| " + " | ".join(columns) + " |")
print("|" + " --- |" * len(columns))
for row in rows:
    print("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in row) + " |")
if args.csv:
    with open(args.csv, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        w.writerows(rows)
    print(f"wrote {args.csv}", file=sys.stderr)
