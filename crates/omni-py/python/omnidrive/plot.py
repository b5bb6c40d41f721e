"""Pictures: the paper's Fig. 4, 9 and 10, and the signals of a simulation run.

Needs matplotlib (``pip install omnidrive[plot]``). Every function returns the figure and,
given ``path``, also writes it (PNG, or any format matplotlib knows by the suffix).
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from ._layout import Layout
from ._sim import SimResult, fig10 as _fig10_data

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - exercised without the extra
        raise ImportError("omnidrive.plot needs matplotlib: pip install 'omnidrive[plot]'") from e
    return plt


def _finish(fig: Figure, path: str | os.PathLike[str] | None) -> Figure:
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def _label(fig: Figure, ax: Any, title: str, xlabel: str, ylabel: str | None, path: str | os.PathLike[str] | None) -> Figure:
    """Titles, axis labels and legend of a chart, then :func:`_finish`."""
    ax.set_xlabel(xlabel)
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend()
    return _finish(fig, path)


def fig4(phis_deg: Sequence[float] = (30.0, 45.0, 60.0), path: str | os.PathLike[str] | None = None) -> Figure:
    """Fig. 4: effective motors by direction (polar) for symmetric robots at several phi."""
    plt = _pyplot()
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="polar")
    h = np.linspace(0.0, 2.0 * np.pi, 361)
    for phi in phis_deg:
        ax.plot(h, Layout.symmetric4(np.radians(phi), 0.08).effective_motors(h), label=f"phi = {phi:g} deg")
    ax.set_title("Effective motors by direction (0 = forward)")
    ax.legend(loc="lower left", bbox_to_anchor=(0.8, -0.1))
    return _finish(fig, path)


def fig9(phis_deg: Sequence[float] = (9.0, 30.0, 45.0, 60.0), path: str | os.PathLike[str] | None = None) -> Figure:
    """Fig. 9: share of the motion provided by the rollers, by direction, for several phi."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    h = np.linspace(0.0, 2.0 * np.pi, 361)
    for phi in phis_deg:
        ax.plot(h, 100.0 * Layout.symmetric4(np.radians(phi), 0.08).roller_share(h), label=f"phi = {phi:g} deg")
    ax.grid(True, alpha=0.3)
    return _label(fig, ax, "Contribution of the small wheels to the motion", "direction of motion (rad, 0 = forward)",
                  "share of the rollers (%)", path)


def fig10(
    intervals: Sequence[float | None] = (None, 0.1, 0.02, 0.005, 0.001), path: str | os.PathLike[str] | None = None
) -> Figure:
    """Fig. 10: a DC motor driven at constant torque by re-computing ``V0 + E`` at intervals."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for interval in intervals:
        t, w = _fig10_data(0.8, interval, 0.6)
        ax.plot(t, w, label="never adjusted" if interval is None else f"every {1000 * interval:g} ms")
    ax.grid(True, alpha=0.3)
    return _label(fig, ax, "Driving a DC motor with a constant torque", "t (s)", "motor speed (rad/s)", path)


def run(result: SimResult, out_dir: str | os.PathLike[str]) -> list[str]:
    """The figures of a run (path, wheel speeds, slip residual with detected events, forces
    against their limits) written to ``out_dir``; returns the file names."""
    plt = _pyplot()
    os.makedirs(out_dir, exist_ok=True)
    log, t = result.log, result.log["t"]
    written = []

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(log["x"], log["y"], label="robot")
    wps = result.scenario.get("command", {}).get("waypoint", [])
    if wps:
        xs = [0.0] + [w["x"] for w in wps]
        ys = [0.0] + [w["y"] for w in wps]
        ax.plot(xs, ys, "o--", label="waypoints")
    ax.set_aspect("equal")
    written.append(os.path.join(out_dir, "path.png"))
    _label(fig, ax, "path", "x (m)", "y (m)", written[-1])

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, s in enumerate(result.wheel("rim").T):
        ax.plot(t, s, label=f"wheel {k + 1}")
    written.append(os.path.join(out_dir, "wheel_speeds.png"))
    _label(fig, ax, "wheel speeds", "t (s)", "rim speed (m/s)", written[-1])

    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(t, log["slip_level"], label="slip level |P m| / rms(m)")
    ax.fill_between(t, 0, log["slip_flag"] * np.nanmax(log["slip_level"]), alpha=0.2, label="slip detected")
    ax.plot(t, log["slip_truth"] * 0.5 * np.nanmax(log["slip_level"]), ":", label="slip (ground truth)")
    written.append(os.path.join(out_dir, "slip.png"))
    _label(fig, ax, "slip residual and detected events", "t (s)", None, written[-1])

    fig, ax = plt.subplots(figsize=(8, 4.5))
    forces, limits = result.wheel("force_cmd"), result.wheel("traction_limit")
    for k in range(forces.shape[1]):
        (line,) = ax.plot(t, forces[:, k], label=f"wheel {k + 1}")
        ax.plot(t, limits[:, k], "--", color=line.get_color(), alpha=0.5)
        ax.plot(t, -limits[:, k], "--", color=line.get_color(), alpha=0.5)
    written.append(os.path.join(out_dir, "forces.png"))
    _label(fig, ax, "commanded forces against the traction limits", "t (s)", "force (N); dashed: traction limits",
           written[-1])
    plt.close("all")
    return written
