"""The wiring self-test: the firmware pushes each wheel in turn and names a swapped or
inverted motor or encoder; then the same verdict from the self-test's logged arrays.

    python examples/python/wiring.py [--swap A B]
"""

from __future__ import annotations

import argparse

import omnidrive as od
import robot_log

p = argparse.ArgumentParser(description="Run the wiring self-test with a planted fault.")
p.add_argument("--swap", type=int, nargs=2, default=[1, 3], metavar=("A", "B"), help="wheels whose cables are swapped")
args = p.parse_args()

fault = {"robot.wiring.swapped_wheels": args.swap}
print("correct robot:", od.wiring_self_test().verdict)
report = od.wiring_self_test(**fault)
print("planted swap:", report.fault, report.wheels, f"margin {report.margin:.1f}")

# The analysis from arrays, as from a real robot's self-test log (t, wheel speeds, gyro, frames).
scenario = od.apply_overrides(None, {**fault, "command.self_test": True, "sim.duration": 0.6 * 4 + 0.05})
log = robot_log.arrays(od.simulate(scenario))
again = od.analyse_wiring(scenario, t=log["t"], wheel_speeds=log["wheel_speeds"], gyro=log["gyro"], fixes=log["fixes"])
print("from the arrays:", again.fault, again.wheels, "same verdict" if again == report else "a different verdict")
