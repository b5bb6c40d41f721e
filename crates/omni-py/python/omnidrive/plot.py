"""Pictures: the paper's Fig. 4, 9 and 10, and the signals of a simulation run.

Needs matplotlib (``pip install matplotlib``: omnidrive's ``plot`` extra). The functions behave like those of
matplotlib's own plotting libraries: each draws on ``ax`` when given (else on a new figure
of the current pyplot backend, so notebooks show it, once, also when the cell ends in the
call) and returns the :class:`Figure`; none
changes the backend, closes a figure or touches global state. Wheels are numbered 0 to
n-1, as in the log's columns. Writing files is separate: :func:`save`, and
:func:`save_paper_figures` and :func:`save_run`, which the command line uses and which draw on
figures of their own that no backend ever sees.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from ._core import Layout, Trajectory
from ._estimation import EstimatedPath, estimate
from ._sim import SimResult
from ._sim import fig10 as _fig10_data
from .errors import ShapeError

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

MISSING = "omnidrive.plot needs matplotlib: pip install matplotlib (omnidrive's plot extra)"


_FIGURE: type[Figure] | None = None
#: Cells IPython started since a figure of omnidrive's was first shown ([count]).
_CELLS = [0]
_COUNTING: set[int] = set()


def _new_cell() -> None:
    _CELLS[0] += 1


def _figure_class() -> type[Figure]:
    """matplotlib's Figure, shown by IPython at most once per cell.

    A cell ending in ``plot.run(r)`` returned the figure, which IPython showed as the cell's
    result, and the inline backend showed it again when the cell ended (it shows every new
    pyplot figure): twice. This Figure shows itself on the first display of a cell and skips
    the others (IPython's ``pre_execute`` event counts the cells), so the result and the
    backend's display are one picture, and a cell that only assigns the figure still shows
    it once."""
    global _FIGURE
    if _FIGURE is None:
        from matplotlib.figure import Figure

        class OmniFigure(Figure):
            _shown_in: int | None = None

            def _ipython_display_(self) -> None:
                from IPython import get_ipython
                from IPython.display import publish_display_data

                shell = get_ipython()
                if shell is None:
                    return
                if id(shell) not in _COUNTING:
                    shell.events.register("pre_execute", _new_cell)
                    _COUNTING.add(id(shell))
                if self._shown_in == _CELLS[0]:
                    return
                self._shown_in = _CELLS[0]
                # What IPython's DisplayFormatter.format gives, without this method again.
                data: dict[str, Any] = {}
                metadata: dict[str, Any] = {}
                for mime, formatter in shell.display_formatter.formatters.items():
                    out = formatter(self)
                    if isinstance(out, tuple):
                        out, metadata[mime] = out
                    if out is not None:
                        data[mime] = out
                publish_display_data(data, metadata)  # type: ignore[no-untyped-call]

        _FIGURE = OmniFigure
    return _FIGURE


def _axes(ax: Axes | None, figsize: tuple[float, float], polar: bool = False) -> tuple[Figure, Axes]:
    """``ax`` and its figure, or a new pyplot figure (the backend stays as it is)."""
    if ax is not None:
        if polar and getattr(ax, "name", "") != "polar":
            raise ShapeError("ax: Fig. 4 is a polar plot: give axes made with projection='polar'")
        fig = ax.get_figure()
        if fig is None:
            raise ShapeError("ax: these axes belong to no figure")
        return fig, ax  # type: ignore[return-value]
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise ImportError(MISSING) from e
    fig = plt.figure(figsize=figsize, FigureClass=_figure_class())
    new = fig.add_subplot(projection="polar") if polar else fig.add_subplot()
    return fig, new


def _standalone(figsize: tuple[float, float], polar: bool = False) -> Axes:
    """Axes of a figure that belongs to no backend (for files only)."""
    try:
        from matplotlib.figure import Figure
    except ImportError as e:
        raise ImportError(MISSING) from e
    fig = Figure(figsize=figsize)
    return fig.add_subplot(projection="polar") if polar else fig.add_subplot()


def _result(result: Any) -> SimResult:
    """``result`` if it is a :class:`SimResult`, else a :class:`ShapeError` naming it."""
    if not isinstance(result, SimResult):
        raise ShapeError(f"result: expected an omnidrive.SimResult, got {type(result).__name__}")
    return result


def _label(ax: Axes, title: str, xlabel: str, ylabel: str, legend: bool = True) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if legend:
        ax.legend(fontsize="small", framealpha=0.9)


def fig4(phis_deg: Sequence[float] = (30.0, 45.0, 60.0), *, ax: Axes | None = None) -> Figure:
    """Fig. 4: effective motors by direction (polar) for symmetric robots at several phi."""
    fig, ax = _axes(ax, (6.5, 6.5), polar=True)
    h = np.linspace(0.0, 2.0 * np.pi, 361)
    for phi in phis_deg:
        ax.plot(h, Layout.symmetric4(np.radians(phi), 0.08).effective_motors(h), label=f"phi = {phi:g} deg")
    ax.set_title("Effective motors by direction of motion")
    ax.set_xlabel("direction of motion (deg, 0 = forward)")
    ax.set_ylabel("effective motors (multiples of one motor's force)", labelpad=28)
    ax.legend(loc="lower left", bbox_to_anchor=(0.85, -0.12), fontsize="small", framealpha=0.9)
    return fig


def fig9(phis_deg: Sequence[float] = (9.0, 30.0, 45.0, 60.0), *, ax: Axes | None = None) -> Figure:
    """Fig. 9: share of the motion provided by the rollers, by direction, for several phi."""
    fig, ax = _axes(ax, (8, 4.5))
    h = np.linspace(0.0, 2.0 * np.pi, 361)
    for phi in phis_deg:
        ax.plot(np.degrees(h), 100.0 * Layout.symmetric4(np.radians(phi), 0.08).roller_share(h), label=f"phi = {phi:g} deg")
    ax.grid(True, alpha=0.3)
    _label(ax, "Contribution of the small wheels to the motion", "direction of motion (deg, 0 = forward)",
           "share of the rollers (%)")
    return fig


def fig10(intervals: Sequence[float | None] = (None, 0.1, 0.02, 0.005, 0.001), *, ax: Axes | None = None) -> Figure:
    """Fig. 10: a DC motor driven at constant torque by re-computing ``V0 + E`` at intervals."""
    fig, ax = _axes(ax, (8, 4.5))
    for interval in intervals:
        t, w = _fig10_data(0.8, interval, 0.6)
        ax.plot(t, w, label="never adjusted" if interval is None else f"adjusted every {1000 * interval:g} ms")
    ax.grid(True, alpha=0.3)
    _label(ax, "Driving a DC motor with a constant torque", "time (s)", "motor speed (rad/s)")
    return fig


def path(result: SimResult, *, ax: Axes | None = None) -> Figure:
    """The true path (and the estimated one, and the waypoints) seen from above."""
    result = _result(result)
    fig, ax = _axes(ax, (6, 6))
    log = result.log
    ax.plot(log["x"], log["y"], label="true path")
    if "est_x" in log:
        ax.plot(log["est_x"], log["est_y"], ":", label="odometry")
    wps = result.scenario.get("command", {}).get("waypoint", [])
    if wps:
        ax.plot([0.0] + [w["x"] for w in wps], [0.0] + [w["y"] for w in wps], "o--", label="waypoints")
    ax.set_aspect("equal", adjustable="datalim")
    _label(ax, "Path", "x (m)", "y (m)")
    return fig


def trajectory(plan: Trajectory, *, samples: int = 200, arrows: int = 9, ax: Axes | None = None) -> Figure:
    """A planned trajectory (:meth:`omnidrive.Planner.plan`) seen from above: the path of
    the centre, coloured by speed, with the heading drawn as arrows at ``arrows`` instants
    evenly spaced in time, and the start and goal."""
    if not isinstance(plan, Trajectory):
        raise ShapeError(f"plan: expected an omnidrive.Trajectory, got {type(plan).__name__}")
    if samples < 2 or arrows < 0:
        raise ShapeError(f"samples = {samples}, arrows = {arrows}: expected samples >= 2 and arrows >= 0")
    fig, ax = _axes(ax, (6, 6))
    r = plan.sample(np.linspace(0.0, plan.duration, samples))
    speed = np.hypot(r["vx"], r["vy"])
    points = ax.scatter(r["x"], r["y"], c=speed, s=6, cmap="viridis")
    fig.colorbar(points, ax=ax, label="speed (m/s)")
    if arrows:
        a = plan.sample(np.linspace(0.0, plan.duration, arrows))
        ax.quiver(a["x"], a["y"], np.cos(a["heading"]), np.sin(a["heading"]), angles="xy", width=0.004,
                  label="heading (body x axis)")
    ax.plot(*plan.start[:2], "o", label="start")
    ax.plot(*plan.goal[:2], "*", markersize=12, label="goal")
    ax.set_aspect("equal", adjustable="datalim")
    _label(ax, f"Planned trajectory: {plan.duration:.3f} s ({plan.template})", "x (m)", "y (m)")
    return fig


def _ellipse_axes(cov: np.ndarray[Any, Any], sigmas: float) -> tuple[float, float, float]:
    """Width, height (m) and angle (degrees) of the ``sigmas`` ellipse of a 2x2 covariance."""
    vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
    vals = np.clip(vals, 0.0, None)
    angle = float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
    return 2 * sigmas * float(np.sqrt(vals[1])), 2 * sigmas * float(np.sqrt(vals[0])), angle


def estimated_path(
    result_or_arrays: SimResult | EstimatedPath | Sequence[Any],
    ax: Axes | None = None,
    *,
    truth: Sequence[Any] | None = None,
    ellipses: int = 12,
    sigmas: float = 3.0,
) -> Figure:
    """The pose estimator's path against the true one, with the ``sigmas``-sigma ellipses of
    the position covariance at ``ellipses`` samples evenly spread. ``result_or_arrays`` is a
    :class:`SimResult` (its log run through :func:`omnidrive.estimate`; the truth and wheel
    odometry from its log), an :class:`EstimatedPath`, or the ``(x, y, heading, covariance)``
    of :meth:`PoseEstimator.run`; ``truth`` an optional ``(x, y)`` of the true path."""
    try:
        from matplotlib.patches import Ellipse
    except ImportError as e:
        raise ImportError(MISSING) from e
    odometry = None
    if isinstance(result_or_arrays, SimResult):
        log = result_or_arrays.log
        est = estimate(result_or_arrays)
        x, y, cov = est.x, est.y, est.covariance
        if truth is None:
            truth = (log["x"], log["y"])
        if "odo_x" in log:
            odometry = (log["odo_x"], log["odo_y"])
    elif isinstance(result_or_arrays, EstimatedPath):
        x, y, cov = result_or_arrays.x, result_or_arrays.y, result_or_arrays.covariance
    else:
        try:
            x, y, _, cov = (np.asarray(a, dtype=float) for a in result_or_arrays)
        except (TypeError, ValueError) as e:
            raise ShapeError(
                "result_or_arrays: expected a SimResult, an EstimatedPath or (x, y, heading, covariance)"
            ) from e
    x, y, cov = np.asarray(x, dtype=float), np.asarray(y, dtype=float), np.asarray(cov, dtype=float)
    if x.ndim != 1 or y.shape != x.shape or cov.shape != (len(x), 3, 3):
        raise ShapeError(
            f"result_or_arrays: x, y (k,) and covariance (k, 3, 3) expected, got {x.shape}, {y.shape}, {cov.shape}"
        )
    fig, ax = _axes(ax, (6, 6))
    if truth is not None:
        ax.plot(np.asarray(truth[0]), np.asarray(truth[1]), label="true path")
    if odometry is not None:
        ax.plot(odometry[0], odometry[1], ":", label="wheel odometry")
    (line,) = ax.plot(x, y, "--", label="estimated path")
    if len(x) and ellipses > 0:
        for k in np.unique(np.linspace(0, len(x) - 1, ellipses).round().astype(int)):
            w, h, angle = _ellipse_axes(cov[k, :2, :2], sigmas)
            ax.add_patch(
                Ellipse((float(x[k]), float(y[k])), w, h, angle=angle, fill=False, color=line.get_color(), alpha=0.6)
            )
        ax.plot([], [], color=line.get_color(), alpha=0.6, label=f"{sigmas:g}-sigma ellipses")
    ax.set_aspect("equal", adjustable="datalim")
    _label(ax, "Estimated path", "x (m)", "y (m)")
    return fig


def wheel_speeds(result: SimResult, *, ax: Axes | None = None) -> Figure:
    """Every wheel's true rim speed over time."""
    result = _result(result)
    fig, ax = _axes(ax, (8, 4.5))
    t = result.log["t"]
    for k, s in enumerate(result.wheel("rim").T):
        ax.plot(t, s, label=f"wheel {k}")
    _label(ax, "Wheel speeds", "time (s)", "rim speed (m/s)")
    return fig


def _spans(t: np.ndarray[Any, Any], flag: np.ndarray[Any, Any]) -> list[tuple[float, float]]:
    on = np.asarray(flag) > 0.5
    edges = np.flatnonzero(np.diff(np.concatenate([[False], on, [False]]).astype(int)))
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    return [(float(t[a]), float(t[b - 1]) + dt) for a, b in zip(edges[::2], edges[1::2])]


def slip(result: SimResult, *, ax: Axes | None = None) -> Figure:
    """The slip level with its threshold; detected slip shaded, true slip hatched."""
    result = _result(result)
    fig, ax = _axes(ax, (8, 4.5))
    log, t = result.log, result.log["t"]
    ax.plot(t, log["slip_level"], color="C0", lw=1, label="slip level |P m| / rms(m)")
    if "slip_threshold" in log:
        ax.plot(t, log["slip_threshold"], "--", color="C3", lw=1, label="threshold")
    for k, (a, b) in enumerate(_spans(t, log["slip_flag"])):
        ax.axvspan(a, b, color="C1", alpha=0.35, lw=0, label="slip detected" if k == 0 else None)
    for k, (a, b) in enumerate(_spans(t, log["slip_truth"])):
        ax.axvspan(a, b, facecolor="none", edgecolor="0.4", hatch="///", lw=0, label="slip (ground truth)" if k == 0 else None)
    _label(ax, "Slip residual and detected slip", "time (s)", "slip level (dimensionless)")
    return fig


def forces(result: SimResult, *, ax: Axes | None = None) -> Figure:
    """Every wheel's commanded force against its traction limits (dashed)."""
    result = _result(result)
    fig, ax = _axes(ax, (8, 4.5))
    t = result.log["t"]
    f, limits = result.wheel("force_cmd"), result.wheel("traction_limit")
    for k in range(f.shape[1]):
        (line,) = ax.plot(t, f[:, k], label=f"wheel {k}")
        ax.plot(t, limits[:, k], "--", color=line.get_color(), alpha=0.5, lw=0.8)
        ax.plot(t, -limits[:, k], "--", color=line.get_color(), alpha=0.5, lw=0.8)
    _label(ax, "Commanded forces and traction limits (dashed)", "time (s)", "force (N)")
    return fig


RUN_PLOTS = {"path": path, "wheel_speeds": wheel_speeds, "slip": slip, "forces": forces}


def run(result: SimResult, *, fig: Figure | None = None) -> Figure:
    """A run's four charts (path, wheel speeds, slip, forces) on one figure (``fig``, or a
    new pyplot figure)."""
    result = _result(result)
    if fig is None:
        try:
            import matplotlib.pyplot as plt
        except ImportError as e:
            raise ImportError(MISSING) from e
        fig = plt.figure(figsize=(13, 9), FigureClass=_figure_class())
    axes = fig.subplots(2, 2).ravel()
    for ax, draw in zip(axes, RUN_PLOTS.values()):
        draw(result, ax=ax)
    fig.tight_layout()
    return fig


def save(fig: Figure, path: str | os.PathLike[str], dpi: int = 120) -> str:
    """Writes a figure (PNG, or any format matplotlib knows by the suffix); returns the path."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    return os.fspath(path)


def save_paper_figures(out_dir: str | os.PathLike[str]) -> list[str]:
    """Writes Fig. 4, 9 and 10 as PNG files in ``out_dir``; returns their paths."""
    os.makedirs(out_dir, exist_ok=True)
    out = []
    for name, draw, polar, size in (("fig4", fig4, True, (6.5, 6.5)), ("fig9", fig9, False, (8, 4.5)),
                                    ("fig10", fig10, False, (8, 4.5))):
        out.append(save(draw(ax=_standalone(size, polar)), os.path.join(out_dir, f"{name}.png")))
    return out


def save_run(result: SimResult, out_dir: str | os.PathLike[str]) -> list[str]:
    """Writes a run's charts (path, wheel speeds, slip, forces) as PNG files in ``out_dir``;
    returns their paths."""
    os.makedirs(out_dir, exist_ok=True)
    sizes = {"path": (6.0, 6.0)}
    return [
        save(draw(result, ax=_standalone(sizes.get(name, (8.0, 4.5)))), os.path.join(out_dir, f"{name}.png"))
        for name, draw in RUN_PLOTS.items()
    ]
