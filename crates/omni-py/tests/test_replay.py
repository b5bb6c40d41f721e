"""The replay page (``report.html``) of the demo in a real browser, headless Chromium driven
by Playwright, and the MCAP export read back with the ``mcap`` reader.

Chromium is Debian's (``scripts/setup`` installs it); Playwright never downloads a browser.
The browser tests skip only where there is no Chromium at all, and fail instead under CI
(``CI`` set), where ``.ci/run`` installs it.

Run as a script, this file also writes the README's screenshot:
``python crates/omni-py/tests/test_replay.py --screenshot docs/figures/replay.png``.
"""

from __future__ import annotations

import io
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest

import omnidrive as od

# Debian's Chromium, headless, with nothing of its own on the network and a fresh profile.
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
VIEWPORT = {"width": 1400, "height": 1000}
# The replay interpolates frames kept at 100 Hz of a 1 kHz log. At the demo's top speeds
# (1.06 m/s, 3.2 rad/s) the nearest log row is at most 0.5 ms away (0.5 mm, 1.6 mrad), and
# a straight line between frames 10 ms apart misses the heading by at most
# alpha dt^2 / 8 = 0.75 mrad at the 60 rad/s^2 limit.
POSITION_TOLERANCE_M = 0.002
HEADING_TOLERANCE_RAD = 0.005
CURSOR_RGB = (0xE6, 0x00, 0x7E)


def chromium() -> str | None:
    """Debian's Chromium, if installed."""
    path = "/usr/bin/chromium"
    return path if os.access(path, os.X_OK) else shutil.which("chromium")


def _need_browser() -> str:
    exe = chromium()
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("Chromium is missing under CI: scripts/setup installs it (apt-get install chromium)")
        pytest.skip("no Chromium on this machine (scripts/setup installs Debian's chromium)")
    if os.environ.get("CI"):
        import playwright.sync_api  # noqa: F401  (under CI a missing Playwright is a failure)
    else:
        pytest.importorskip("playwright.sync_api")
    return exe


class Browser:
    """A page of headless Chromium with every console message, page error and request
    recorded; requests other than the page's own file are aborted."""

    def __init__(self, exe: str, url: str) -> None:
        from playwright.sync_api import sync_playwright

        self.url = url
        self.console: list[tuple[str, str]] = []
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.blocked: list[str] = []
        self._profile = tempfile.mkdtemp(prefix="omni-chromium-")
        self._pw = sync_playwright().start()
        self.context = self._pw.chromium.launch_persistent_context(
            self._profile, executable_path=exe, headless=True, args=CHROMIUM_ARGS, viewport=VIEWPORT
        )
        self.context.on("request", lambda r: self.requests.append(r.url))
        self.context.route("**/*", self._route)
        self.page = self.context.new_page()
        self.page.on("console", lambda m: self.console.append((m.type, m.text)))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(url)
        self.page.wait_for_function("document.documentElement.dataset.omniReady === '1'", timeout=15_000)

    def _route(self, route: Any) -> None:
        if route.request.url == self.url:
            route.continue_()
        else:
            self.blocked.append(route.request.url)
            route.abort()

    def js(self, expression: str) -> Any:
        return self.page.evaluate(expression)

    def close(self) -> None:
        self.context.close()
        self._pw.stop()
        shutil.rmtree(self._profile, ignore_errors=True)


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[od.SimResult, Path]:
    result = od.simulate()
    path = tmp_path_factory.mktemp("replay") / "report.html"
    result.to_html(path)
    return result, path


@pytest.fixture(scope="module")
def browser(demo: tuple[od.SimResult, Path]) -> Iterator[Browser]:
    exe = _need_browser()
    b = Browser(exe, demo[1].resolve().as_uri())
    yield b
    b.close()


def logged_pose(result: od.SimResult, t: float) -> tuple[float, float, float, float]:
    """(time, x, y, heading) of the log row nearest ``t``."""
    k = int(np.argmin(np.abs(result.log["t"] - t)))
    return float(result.log["t"][k]), float(result.log["x"][k]), float(result.log["y"][k]), float(result.log["heading"][k])


def assert_pose_matches_log(result: od.SimResult, pose: dict[str, float]) -> None:
    _, x, y, heading = logged_pose(result, pose["t"])
    assert math.hypot(pose["x"] - x, pose["y"] - y) < POSITION_TOLERANCE_M, (pose, x, y)
    assert abs(math.remainder(pose["heading"] - heading, math.tau)) < HEADING_TOLERANCE_RAD, (pose, heading)


def cursor_columns(png: bytes) -> list[int]:
    """The pixel columns of a screenshot where the cursor's colour appears."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    hit = np.all(np.abs(img - np.array(CURSOR_RGB)) <= 12, axis=2)
    return [int(c) for c in np.nonzero(hit.any(axis=0))[0]]


def distinct_colours(rgb: Any) -> int:
    c = np.asarray(rgb).reshape(-1, 3).astype(np.int64)
    return len(np.unique((c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]))


def test_the_inline_replay_runs_in_its_iframe_offline(demo: tuple[od.SimResult, Path], tmp_path: Path) -> None:
    """SimResult.replay() as a notebook shows it: the page in an iframe's srcdoc, sandboxed to
    its scripts, inside another page. It becomes ready, draws, and asks for nothing."""
    exe = _need_browser()
    from playwright.sync_api import sync_playwright

    result, _ = demo
    wrapper = tmp_path / "notebook.html"
    wrapper.write_text(f"<!DOCTYPE html><html><body>{result.replay(600)._repr_html_()}</body></html>", encoding="utf-8")
    url = wrapper.resolve().as_uri()
    requests: list[str] = []
    errors: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport=VIEWPORT)
        page.on("request", lambda r: requests.append(r.url))
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        page.wait_for_selector("iframe")
        frame = page.frames[1]
        frame.wait_for_function("document.documentElement.dataset.omniReady === '1'", timeout=15_000)
        t0, t1 = frame.evaluate("omniReplay.range()")
        frame.evaluate(f"omniReplay.seek({(t0 + t1) / 2})")
        pose = frame.evaluate("omniReplay.robotPose()")
        browser.close()
    assert errors == []
    assert requests == [url]  # the srcdoc page loads nothing
    assert_pose_matches_log(result, pose)


def test_demo_report_is_small_and_offline(demo: tuple[od.SimResult, Path]) -> None:
    _, path = demo
    text = path.read_text(encoding="utf-8")
    assert path.stat().st_size < 5_000_000
    assert "http://" not in text and "https://" not in text
    assert "default-src 'none'" in text


def test_play_advances_the_replay(browser: Browser) -> None:
    t0, t1 = browser.js("omniReplay.range()")
    browser.js(f"omniReplay.seek({t0})")
    browser.page.click("#play")
    assert browser.js("omniReplay.playing()")
    time.sleep(0.6)
    browser.page.click("#play")
    assert not browser.js("omniReplay.playing()")
    played = browser.js("omniReplay.time()")
    # About 0.6 s of simulated time at 1x; at least a third of it on a loaded machine.
    assert t0 + 0.2 < played < t0 + 2.0, played
    time.sleep(0.2)
    assert browser.js("omniReplay.time()") == played
    # Faster playback goes faster.
    browser.js("omniReplay.setSpeed(4); omniReplay.play()")
    time.sleep(0.3)
    browser.js("omniReplay.pause(); omniReplay.setSpeed(1)")
    assert browser.js("omniReplay.time()") > played + 0.4
    # Space toggles once, whether the Play button has the focus or not.
    for focus in ("#play", "#view"):
        if focus == "#play":
            browser.page.focus(focus)
        else:
            browser.page.locator(focus).click()  # a canvas takes no focus: the page has it
        before = browser.js("omniReplay.playing()")
        browser.page.keyboard.press(" ")
        assert browser.js("omniReplay.playing()") != before, focus
        browser.js("omniReplay.pause()")
    assert t1 > t0


def test_scrubber_moves_the_robot_to_the_logged_pose(browser: Browser, demo: tuple[od.SimResult, Path]) -> None:
    result, _ = demo
    for t in (0.5, 1.234, 3.333, 6.02, 9.87):  # the scrubber steps by 1 ms
        browser.page.eval_on_selector(
            "#scrubber", "(e, t) => { e.value = String(t); e.dispatchEvent(new Event('input', {bubbles: true})); }", t
        )
        assert browser.js("omniReplay.time()") == pytest.approx(t, abs=1e-9)
        pose = browser.js("omniReplay.robotPose()")
        assert pose["t"] == pytest.approx(t, abs=1e-9)
        assert_pose_matches_log(result, pose)
    # A real click on the middle of the scrubber lands near the middle of the run.
    t0, t1 = browser.js("omniReplay.range()")
    browser.page.locator("#scrubber").click()
    t = browser.js("omniReplay.time()")
    assert abs(t - (t0 + t1) / 2) < 0.03 * (t1 - t0), t
    assert_pose_matches_log(result, browser.js("omniReplay.robotPose()"))
    # And seek() itself, at a logged time exactly.
    _, x, y, _ = logged_pose(result, 4.5)
    browser.js("omniReplay.seek(4.5)")
    pose = browser.js("omniReplay.robotPose()")
    assert math.hypot(pose["x"] - x, pose["y"] - y) < 1e-4


def test_chart_cursor_follows_and_clicks_seek(browser: Browser, demo: tuple[od.SimResult, Path]) -> None:
    result, _ = demo
    n = browser.js("omniReplay.chartCount()")
    assert n >= 6
    browser.js("omniReplay.seek(3.0)")
    assert browser.js("omniReplay.cursorTimes()") == [3.0] * n
    # The cursor is drawn where the chart puts t = 3 s.
    for i in (0, n - 1):
        area = browser.js(f"omniReplay.chartArea({i})")
        canvas = browser.page.locator("canvas.chart").nth(i)
        expected = area["plotLeft"] + (3.0 - area["t0"]) / (area["t1"] - area["t0"]) * (area["plotRight"] - area["plotLeft"])
        cols = cursor_columns(canvas.screenshot())
        assert cols and all(abs(c - expected) <= 2 for c in cols), (i, expected, cols)
    # While playing, every chart's cursor follows the replay's clock.
    browser.js("omniReplay.play()")
    time.sleep(0.3)
    browser.js("omniReplay.pause()")
    now = browser.js("omniReplay.time()")
    assert now > 3.05
    assert browser.js("omniReplay.cursorTimes()") == [now] * n
    # A click on a chart moves the replay to the time under the mouse.
    i = min(3, n - 1)
    canvas = browser.page.locator("canvas.chart").nth(i)
    area = browser.js(f"omniReplay.chartArea({i})")
    target = 7.5
    frac = (target - area["t0"]) / (area["t1"] - area["t0"])
    x = area["plotLeft"] + frac * (area["plotRight"] - area["plotLeft"])
    canvas.click(position={"x": x, "y": area["height"] / 2})
    per_pixel = (area["t1"] - area["t0"]) / (area["plotRight"] - area["plotLeft"])
    t = browser.js("omniReplay.time()")
    assert abs(t - target) <= per_pixel, (t, per_pixel)
    assert browser.js("omniReplay.cursorTimes()") == [t] * n
    assert_pose_matches_log(result, browser.js("omniReplay.robotPose()"))
    assert float(browser.page.input_value("#scrubber")) == pytest.approx(t, abs=1e-3)


def test_screenshot_is_not_blank(browser: Browser) -> None:
    from PIL import Image

    browser.js("omniReplay.seek(6.1)")
    page = Image.open(io.BytesIO(browser.page.screenshot())).convert("RGB")
    assert page.size == (VIEWPORT["width"], VIEWPORT["height"])
    assert distinct_colours(np.asarray(page)) > 300
    view = Image.open(io.BytesIO(browser.page.locator("#view").screenshot())).convert("RGB")
    colours = np.asarray(view).reshape(-1, 3)
    assert distinct_colours(colours) > 50
    # Not a white page with a few specks: grid, patch, paths and robot cover some of it.
    assert np.mean(np.any(colours < 245, axis=1)) > 0.03


def test_no_console_error_and_no_network_request(browser: Browser) -> None:
    # Exercise the page once more: play, wheel filter, legend toggle, zoom, follow.
    browser.js("omniReplay.seek(1.0); omniReplay.play()")
    time.sleep(0.2)
    browser.js("omniReplay.pause()")
    browser.page.locator("#wheel-filter input").first.uncheck()
    browser.page.locator(".series").first.click()
    browser.page.locator("#follow").check()
    browser.page.mouse.move(300, 300)
    browser.page.mouse.wheel(0, -300)
    browser.page.keyboard.press("ArrowRight")
    assert [m for m in browser.console if m[0] in ("error", "warning")] == []
    assert browser.errors == []
    assert browser.blocked == []
    assert set(browser.requests) == {browser.url}


def test_python_writers_and_cli(tmp_path: Path) -> None:
    scenario = od.apply_overrides(od.default_scenario(demo=False), {"sim.duration": 0.3})
    scenario["command"]["segment"] = [{"duration": 0.3, "vx": 0.3}]
    result = od.simulate(scenario)
    # A summary with NaN (JSON has none) is written with null.
    result.summary["detection_latency_mean_ms"] = float("nan")
    result.to_html(tmp_path / "r.html")
    text = (tmp_path / "r.html").read_text(encoding="utf-8")
    start = text.index('type="application/json">') + len('type="application/json">')
    data = json.loads(text[start : text.index("</script>", start)])
    assert data["summary"]["detection_latency_mean_ms"] is None
    assert list(data["summary"])[0] == "scenario"
    with pytest.raises(OSError):
        result.to_html(tmp_path / "missing" / "r.html")
    with pytest.raises(od.ShapeError):
        od.SimResult({"t": np.zeros(3), "x": np.zeros(2)}, result.summary, result.scenario).to_html(tmp_path / "s.html")
    with pytest.raises(od.OmniError, match="no column t"):
        od.SimResult({"x": np.zeros(2)}, result.summary, result.scenario).to_mcap(tmp_path / "s.mcap")
    scen = tmp_path / "s.toml"
    scen.write_text("[sim]\nduration = 0.2\n[command]\nsegment = [{ duration = 0.2, vx = 0.5 }]\n")
    out = subprocess.run(
        [sys.executable, "-m", "omnidrive", "simulate", str(scen), "--out", str(tmp_path / "cli")],
        capture_output=True, text=True, check=True,
    )
    assert "report.html" in out.stdout
    assert (tmp_path / "cli" / "report.html").stat().st_size > 10_000


def test_mcap_reads_back(demo: tuple[od.SimResult, Path], tmp_path: Path) -> None:
    from mcap.reader import make_reader

    result, _ = demo
    path = tmp_path / "run.mcap"
    result.to_mcap(path)
    t = result.log["t"]
    rows = len(t)
    ns = np.round(t * 1e9).astype(np.int64)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {s.id: s for s in summary.schemas.values()}
        channels = {c.topic: c for c in summary.channels.values()}
        times: dict[str, list[int]] = {}
        first: dict[str, Any] = {}
        at_row: dict[str, Any] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            times.setdefault(channel.topic, []).append(message.log_time)
            assert message.publish_time == message.log_time
            if channel.topic not in first:
                first[channel.topic] = json.loads(message.data)
            if message.log_time == ns[1234] and channel.topic not in at_row:
                at_row[channel.topic] = json.loads(message.data)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    expected_schema = {
        "/tf": "foxglove.FrameTransform",
        "/scene/robot": "foxglove.SceneUpdate",
        "/scene/world": "foxglove.SceneUpdate",
        "/pose/true": "foxglove.PoseInFrame",
        "/pose/commanded": "foxglove.PoseInFrame",
        "/events": "foxglove.Log",
        "/wheels": "omni.Wheels",
        "/forces": "omni.Forces",
        "/motors": "omni.Motors",
        "/slip": "omni.Slip",
        "/twist": "omni.Twists",
        "/tracking": "omni.Tracking",
        "/status": "omni.Status",
        "/log/other": "omni.LogColumns",
    }
    for topic, name in expected_schema.items():
        c = channels[topic]
        assert c.message_encoding == "json"
        assert (schemas[c.schema_id].name, schemas[c.schema_id].encoding) == (name, "jsonschema"), topic
        json.loads(schemas[c.schema_id].data)
    # Every log row on the signal topics, at the row's time in nanoseconds.
    for topic in ("/tf", "/pose/true", "/pose/commanded", "/wheels", "/forces", "/motors", "/slip", "/twist", "/tracking", "/status", "/log/other"):
        assert summary.statistics is not None
        assert summary.statistics.channel_message_counts[channels[topic].id] == rows, topic
        assert times[topic] == ns.tolist(), topic
    # The scenes: row 0, then every rows_per_message rows (50 Hz and 1 Hz of simulated time).
    dt = (t[-1] - t[0]) / (rows - 1)
    for topic, rate in (("/scene/robot", 50.0), ("/scene/world", 1.0)):
        every = int(channels[topic].metadata["rows_per_message"])
        assert every * dt == pytest.approx(1.0 / rate)
        assert times[topic] == ns[::every].tolist(), topic
    # Contents against the log, at row 1234.
    k = 1234
    tf = at_row["/tf"]
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "robot")
    assert tf["translation"]["x"] == result.log["x"][k] and tf["translation"]["y"] == result.log["y"][k]
    assert 2 * math.atan2(tf["rotation"]["z"], tf["rotation"]["w"]) == pytest.approx(
        math.remainder(result.log["heading"][k], math.tau), abs=1e-12
    )
    assert at_row["/pose/commanded"]["pose"]["position"]["x"] == result.log["ideal_x"][k]
    assert at_row["/wheels"]["rim"] == [result.log[f"rim_{j}"][k] for j in range(4)]
    assert at_row["/forces"]["traction_limit"] == [result.log[f"traction_limit_{j}"][k] for j in range(4)]
    assert at_row["/log/other"]["truth_before_vx"] == result.log["truth_before_vx"][k]
    robot = first["/scene/robot"]["entities"][0]
    assert robot["frame_id"] == "robot" and len(robot["cubes"]) == 4
    assert [x["text"] for x in robot["texts"]] == ["0", "1", "2", "3"]
    # Events: the motor failure at 6 s, at the first row at or after it.
    with open(path, "rb") as f:
        events = [(m.log_time, json.loads(m.data)["message"]) for _, _, m in make_reader(f).iter_messages(topics=["/events"])]
    failure = [e for e in events if "motor_failure" in e[1]]
    assert failure == [(int(ns[np.argmax(t >= 6.0)]), "scheduled fault: motor_failure on wheel 0")]
    assert any("slip begins" in e[1] for e in events)
    assert metadata["omni-sim run"]["wheels"] == "4"


def screenshot(out: Path, t: float = 2.35) -> None:
    """Writes the README's picture: the demo's replay at ``t`` s."""
    exe = chromium()
    if exe is None:
        raise SystemExit("no Chromium: run scripts/setup")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "report.html"
        od.simulate().to_html(path)
        b = Browser(exe, path.resolve().as_uri())
        try:
            b.js(f"omniReplay.seek({t})")
            b.page.screenshot(path=str(out))
        finally:
            b.close()


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--screenshot":
        screenshot(Path(sys.argv[2]))
    else:
        raise SystemExit(__doc__)
