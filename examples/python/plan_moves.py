"""Plan 1 m moves in eight directions for a robot, as fast as each direction allows, and
what one acceleration for every direction (the weakest, as a trapezoid profile with a single
limit is configured) would cost.

    python examples/python/plan_moves.py [--scenario mecanum] [--distance 1.0] [--plot plan.png]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import omnidrive


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=None, help="a shipped scenario's name or a TOML path (default: the default robot)")
    parser.add_argument("--distance", type=float, default=1.0, help="m")
    parser.add_argument("--plot", default=None, help="write the diagonal move's picture here (needs matplotlib)")
    args = parser.parse_args()

    planner = omnidrive.Planner(args.scenario)
    print(planner)
    weakest = min(planner.capacity(a) for a in np.radians(np.arange(0, 360, 5)))
    print(f"weakest direction's acceleration {weakest:.6f} m/s^2")
    for deg in range(0, 360, 45):
        u = (math.cos(math.radians(deg)), math.sin(math.radians(deg)))
        plan = planner.plan((0, 0, 0), (args.distance * u[0], args.distance * u[1], 0))
        peak = plan.sample(np.linspace(0, plan.duration, 201))
        speed = float(np.max(np.hypot(peak["vx"], peak["vy"])))
        print(
            f"direction {deg:3d} deg: {plan.duration:.6f} s, acceleration {planner.capacity(math.radians(deg)):.6f} m/s^2,"
            f" peak speed {speed:.3f} m/s ({plan.template})"
        )
    top = min(planner.wheel_speed_limit / np.max(np.abs(planner.D[:, :2] @ (math.cos(a), math.sin(a))))
              for a in np.radians(np.arange(0, 360, 5)))
    d = args.distance
    single = 2 * math.sqrt(d / weakest) if d * weakest <= top * top else d / top + top / weakest
    print(f"one acceleration ({weakest:.3f} m/s^2) and one top speed ({top:.3f} m/s) for every direction: {single:.4f} s")
    if args.plot:
        from matplotlib.figure import Figure

        from omnidrive import plot

        fig = Figure()
        plan = planner.plan((0, 0, 0), (d, d, math.pi / 2))
        plot.trajectory(plan, ax=fig.add_subplot())
        fig.savefig(args.plot, dpi=100)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
