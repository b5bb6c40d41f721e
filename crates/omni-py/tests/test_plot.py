"""Plots that behave like matplotlib's own libraries: under the notebook's inline backend
(matplotlib-inline, the backend of ``%matplotlib inline``) they leave the backend and the
user's figures alone, draw on a given ``ax``, return the Figure, label every axis with its
unit and shade slip events; the file helpers use figures no backend sees."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")
pytest.importorskip("matplotlib_inline")

CHECK = textwrap.dedent(
    """
    import json, sys
    import matplotlib
    matplotlib.use("module://matplotlib_inline.backend_inline")
    import matplotlib.pyplot as plt
    import numpy as np
    import omnidrive as od
    from omnidrive import plot

    backend = matplotlib.get_backend()
    mine, my_ax = plt.subplots()          # the user's own figure, open
    my_ax.plot([0, 1], [1, 0], label="mine")
    report = {"backend_before": backend, "checks": []}

    s = od.default_scenario(demo=False)
    s["sim"]["duration"] = 0.6
    s["command"]["segment"] = [{"duration": 0.6, "vx": 1.5, "vy": 0.0, "omega": 0.0, "frame": "body"}]
    s["floor"]["patch"] = [{"x_min": 0.1, "x_max": 0.3, "y_min": -1, "y_max": 1, "mu": 0.05}]
    run = od.simulate(s)
    made = []
    for name, draw in [("fig4", lambda: plot.fig4()), ("fig9", lambda: plot.fig9()), ("fig10", lambda: plot.fig10()),
                       ("path", lambda: plot.path(run)), ("wheel_speeds", lambda: plot.wheel_speeds(run)),
                       ("slip", lambda: plot.slip(run)), ("forces", lambda: plot.forces(run)), ("run", lambda: plot.run(run))]:
        fig = draw()
        made.append(fig)
        for ax in fig.axes:
            report["checks"].append({"plot": name, "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
                                     "legend": [t.get_text() for t in (ax.get_legend().get_texts() if ax.get_legend() else [])],
                                     "patches": len(ax.patches), "figure_is_registered": plt.fignum_exists(fig.number)})
    # On the user's own axes: nothing new is created.
    count = len(plt.get_fignums())
    returned = plot.fig9(ax=my_ax)
    report["own_axes_same_figure"] = returned is mine and len(plt.get_fignums()) == count
    report["backend_after"] = matplotlib.get_backend()
    report["users_figure_open"] = plt.fignum_exists(mine.number)
    report["users_lines"] = [l.get_label() for l in my_ax.get_lines()][:1]
    report["open_figures"] = len(plt.get_fignums())
    report["made"] = len(made)
    print(json.dumps(report))
    """
)


def test_plots_under_the_inline_backend_leave_backend_and_figures_alone() -> None:
    out = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["backend_before"] == report["backend_after"] == "module://matplotlib_inline.backend_inline"
    assert report["users_figure_open"] and report["users_lines"] == ["mine"]
    assert report["own_axes_same_figure"]
    # Every figure we made is still open (we close nothing) besides the user's.
    assert report["open_figures"] == report["made"] + 1
    for c in report["checks"]:
        assert c["figure_is_registered"], c
        for label in (c["xlabel"], c["ylabel"]):
            assert "(" in label and ")" in label, f"{c['plot']}: axis label without a unit: {label!r}"
        assert c["legend"], f"{c['plot']}: no legend"
    slip = [c for c in report["checks"] if c["plot"] == "slip"][0]
    assert "slip detected" in slip["legend"] and slip["patches"] >= 1, slip
    fig4 = [c for c in report["checks"] if c["plot"] == "fig4"][0]
    assert "effective motors" in fig4["ylabel"]
    wheels = [c for c in report["checks"] if c["plot"] == "wheel_speeds"][0]
    assert wheels["legend"] == ["wheel 0", "wheel 1", "wheel 2", "wheel 3"]


def test_file_helpers_use_figures_no_backend_sees(tmp_path: Path) -> None:
    import matplotlib.pyplot as plt

    from omnidrive import plot

    before = plt.get_fignums()
    files = plot.save_paper_figures(tmp_path)
    assert [Path(f).name for f in files] == ["fig4.png", "fig9.png", "fig10.png"]
    assert all(Path(f).stat().st_size > 10_000 for f in files)
    assert plt.get_fignums() == before


def test_fig4_needs_polar_axes() -> None:
    from matplotlib.figure import Figure

    import omnidrive as od
    from omnidrive import plot

    with pytest.raises(od.ShapeError, match="polar"):
        plot.fig4(ax=Figure().add_subplot())
