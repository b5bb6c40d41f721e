"""Ctrl-C inside a long Rust call: simulate and simulate_batch stop within a bound after SIGINT
with a KeyboardInterrupt (never an InternalError or a panic), and the interpreter stays usable
(the next call works). Each test sends SIGINT to its own process, as Ctrl-C in a terminal does."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Callable

import pytest

import omnidrive as od

# Sent this long after the call starts; the call must raise within BOUND after the signal.
AFTER = 0.3
BOUND = 0.25


def long_scenario(duration: float = 600.0) -> dict[str, Any]:
    """The demo robot for ``duration`` s (about 5 s of work at the measured 125 simulated seconds
    per wall second), logged every 100 ticks to keep the log small."""
    return od.apply_overrides(None, {"sim.duration": duration, "sim.log_every": 100})


def interrupted(call: Callable[[], Any]) -> float:
    """Seconds from the SIGINT to the KeyboardInterrupt out of ``call``."""
    sent: list[float] = []

    def send() -> None:
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(AFTER, send)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            call()
        return time.perf_counter() - sent[0]
    finally:
        timer.cancel()


def short_run() -> od.SimResult:
    return od.simulate(od.apply_overrides(None, {"sim.duration": 0.2}))


@pytest.mark.skipif(sys.platform == "win32", reason="os.kill(SIGINT) is not Ctrl-C on Windows")
def test_ctrl_c_stops_a_long_simulate_promptly_and_the_next_call_works() -> None:
    late = interrupted(lambda: od.simulate(long_scenario()))
    assert late < BOUND, f"KeyboardInterrupt {late:.3f} s after SIGINT"
    assert short_run().summary["duration_s"] == pytest.approx(0.2)


@pytest.mark.skipif(sys.platform == "win32", reason="os.kill(SIGINT) is not Ctrl-C on Windows")
def test_ctrl_c_stops_a_long_simulate_batch_promptly_and_the_next_call_works() -> None:
    # Four variants of 600 s on the worker threads: about 10 s of work on two cores.
    late = interrupted(lambda: od.simulate_batch(long_scenario(), grid={"sim.seed": [1, 2, 3, 4]}))
    assert late < BOUND, f"KeyboardInterrupt {late:.3f} s after SIGINT"
    batch = od.simulate_batch(od.apply_overrides(None, {"sim.duration": 0.2}), grid={"sim.seed": [1, 2]})
    assert [r.summary["duration_s"] for r in batch] == pytest.approx([0.2, 0.2])


@pytest.mark.skipif(sys.platform == "win32", reason="os.kill(SIGINT) is not Ctrl-C on Windows")
def test_ctrl_c_in_a_fresh_process_is_a_keyboard_interrupt_not_an_internal_error() -> None:
    """In a fresh process numpy's array API was first touched after the run, with the signal
    pending: rust-numpy panicked ('Failed to access NumPy array API capsule') and Python got an
    InternalError. The API is now initialised when omnidrive is imported."""
    code = (
        "import os, signal, threading, time\n"
        "import omnidrive as od\n"
        "s = od.apply_overrides(None, {'sim.duration': 600.0, 'sim.log_every': 100})\n"
        f"threading.Timer({AFTER}, os.kill, (os.getpid(), signal.SIGINT)).start()\n"
        "t = time.perf_counter()\n"
        "try:\n"
        "    od.simulate(s)\n"
        "except KeyboardInterrupt:\n"
        "    print('KeyboardInterrupt after', round(time.perf_counter() - t, 3))\n"
        "print('next run', od.simulate(od.apply_overrides(None, {'sim.duration': 0.1})).summary['duration_s'])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "panicked" not in out.stderr and "InternalError" not in out.stderr, out.stderr
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("KeyboardInterrupt after"), out.stdout
    assert float(lines[0].split()[-1]) < AFTER + BOUND
    assert lines[1].startswith("next run ") and float(lines[1].split()[-1]) == pytest.approx(0.1)
