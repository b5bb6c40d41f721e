"""A parameter sweep into a DataFrame and one plot of it: the demo's tracking error over floor
friction, one line per robot mass (needs pandas and matplotlib: pip install
'omnidrive[dataframe,plot]').

    python examples/python/sweep_dataframe.py [--duration S] [--out sweep.png]
"""

from __future__ import annotations

import argparse
import sys

from matplotlib.figure import Figure

import omnidrive as od

p = argparse.ArgumentParser(description="Sweep floor friction and mass over the demo into a DataFrame.")
p.add_argument("--duration", type=float, default=6.0, help="simulated seconds per variant")
p.add_argument("--out", default="sweep.png", help="the plot (PNG)")
args = p.parse_args()

base = od.apply_overrides("demo", {"sim.duration": args.duration})
results = od.simulate_batch(base, grid={"floor.mu": [0.3, 0.45, 0.6, 0.8, 1.0], "robot.mass": [2.0, 3.0]})
df = od.summaries_to_dataframe(results)  # one row per variant: floor.mu, robot.mass, then the summary

table = df[["floor.mu", "robot.mass", "tracking_rms", "slip_events", "energy_j"]]
print(table.to_csv(index=False), end="")  # every digit, for a spreadsheet or a test

fig = Figure(figsize=(6, 4))  # a figure of its own: pyplot's state and backend stay as they are
ax = fig.add_subplot()
for mass, rows in df.groupby("robot.mass"):
    ax.plot(rows["floor.mu"], rows["tracking_rms"], marker="o", label=f"{mass:g} kg")
ax.set_xlabel("floor friction coefficient mu")
ax.set_ylabel(f"tracking RMS: {results[0].summary['tracking_metric']}")
ax.set_title(f"demo, {args.duration:g} s per variant")
ax.legend(title="robot mass")
fig.tight_layout()
fig.savefig(args.out, dpi=100)
print(f"wrote {args.out}", file=sys.stderr)
