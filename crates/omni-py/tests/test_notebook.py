"""omnidrive in a Jupyter notebook, through IPython's display machinery in a real kernel
(nbclient, the inline matplotlib backend): a cell ending in a plot shows its figure once, and a
SimResult shows its replay page inline (an iframe's srcdoc, offline, within the page's
Content-Security-Policy)."""

from __future__ import annotations

import html
import re
from typing import Any

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("matplotlib")

SETUP = """\
%matplotlib inline
import omnidrive as od
from omnidrive import plot
r = od.simulate(od.apply_overrides(None, {"sim.duration": 0.5}))"""


def run(*cells: str) -> list[list[dict[str, Any]]]:
    """The outputs of each cell after SETUP, executed in a fresh kernel."""
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in (SETUP, *cells)])
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3", allow_errors=True).execute()
    return [list(c.outputs) for c in nb.cells[1:]]


def images(outputs: list[dict[str, Any]]) -> int:
    return sum("image/png" in o.get("data", {}) for o in outputs)


@pytest.fixture(scope="module")
def cells() -> list[list[dict[str, Any]]]:
    return run(
        "plot.run(r)",
        "plot.path(r)",
        "fig = plot.wheel_speeds(r)",
        "fig",
        "plot.fig9()",
        "r.show()",
        "r",
    )


def test_a_cell_ending_in_a_plot_shows_its_figure_once(cells: list[list[dict[str, Any]]]) -> None:
    run_, path, assigned, again, fig9 = cells[:5]
    assert images(run_) == 1, run_
    assert images(path) == 1, path
    assert images(assigned) == 1, assigned  # shown by the backend at the end of the cell
    assert images(again) == 1, again  # and again when asked for in a later cell
    assert images(fig9) == 1, fig9


def test_show_embeds_the_replay_page_offline(cells: list[list[dict[str, Any]]]) -> None:
    show = cells[5]
    (frame,) = [o["data"]["text/html"] for o in show if "text/html" in o.get("data", {})]
    m = re.fullmatch(r'<iframe srcdoc="([^"]*)" sandbox="allow-scripts" style="[^"]*"( title="[^"]*")?></iframe>', frame)
    assert m, frame[:300]
    page = html.unescape(m.group(1))
    assert page.startswith("<!DOCTYPE html>")
    # The page's own policy: nothing from the network, scripts and styles inline only.
    assert "Content-Security-Policy" in page and "default-src 'none'" in page
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", page)
    # The result's own repr stays the small summary table, not the page.
    summary = cells[6]
    (table,) = [o["data"]["text/html"] for o in summary if "text/html" in o.get("data", {})]
    assert "<table>" in table and "<iframe" not in table and len(table) < 20_000
