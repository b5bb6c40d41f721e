"""Motion planning: near time-optimal trajectories inside the robot's direction-dependent
envelope (omni-core's planner, through :class:`omnidrive.Planner`)."""

from __future__ import annotations

from typing import Any

import numpy.typing as npt

from ._core import Planner, Trajectory


def plan(
    robot_or_scenario: Any,
    start: npt.ArrayLike,
    goal: npt.ArrayLike,
    *,
    start_twist: npt.ArrayLike | None = None,
    goal_twist: npt.ArrayLike | None = None,
    margin: float = 0.1,
    speed_margin: float = 0.05,
) -> Trajectory:
    """A plan from ``start`` ``(x, y, heading)`` to ``goal`` (world frame, m and rad) for a
    :class:`Planner` or a scenario's robot (a TOML path, a shipped scenario's name, a dict,
    or None for the default robot), keeping ``margin`` of the acceleration envelope and
    ``speed_margin`` of the wheel-speed limit for feedback (a given Planner keeps its own).
    ``start_twist`` and ``goal_twist`` are body-frame ``(vx, vy, omega)`` at their headings
    (None: at rest; the goal's omega must be 0). A plan that cannot be made raises
    :class:`~omnidrive.errors.PlanningError`.

    >>> import omnidrive
    >>> round(omnidrive.plan(None, (0, 0, 0), (1, 0, 0)).duration, 3)
    1.154
    """
    planner = (
        robot_or_scenario
        if isinstance(robot_or_scenario, Planner)
        else Planner(robot_or_scenario, margin=margin, speed_margin=speed_margin)
    )
    return planner.plan(start, goal, start_twist=start_twist, goal_twist=goal_twist)
