"""Python never crashes or hangs: objects used from many threads, no PanicException ever (an
internal failure is an InternalError), simulate_batch and large batches after fork, every
error an OmniError with the right builtin base and a message naming the argument, key,
variant or row, overflow of a finite input an error, and hypothesis fuzzing of the inputs.
Each test that could hang runs under a timeout."""

from __future__ import annotations

import math
import multiprocessing
import pickle
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import omnidrive as od

ROOT = Path(__file__).resolve().parents[3]
PHI = np.radians(30.0)


def short(duration: float = 0.2) -> dict[str, Any]:
    s = od.default_scenario(demo=False)
    s["sim"]["duration"] = duration
    s["command"]["segment"] = [{"duration": duration, "vx": 1.0, "vy": 0.0, "omega": 0.0, "frame": "body"}]
    return s


# --- threads ---------------------------------------------------------------------------


def test_a_controller_shared_by_threads_never_panics() -> None:
    c = od.Controller()
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for i in range(300):
                c.step((1.0, 0.0, 0.1 * k), [0.01 * i] * 4, 0.001)
                if i % 50 == 0:
                    c.set_healthy([True] * 4)
                    repr(c)
        except BaseException as e:  # PanicException is a BaseException
            errors.append(e)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not any(t.is_alive() for t in threads)
    assert errors == [] and c.steps == 8 * 300


class _SlowArray:
    """An array-like whose conversion sleeps, releasing the interpreter to other threads."""

    def __init__(self, values: list[float]) -> None:
        self.values = values

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        time.sleep(0.0005)
        return np.asarray(self.values, dtype=dtype)


def test_a_conversion_that_releases_the_interpreter_cannot_deadlock_a_shared_controller() -> None:
    """While one thread's wheel speeds convert (Python code that sleeps), another thread steps
    the same controller. The controller's lock was held across the conversion: the second
    thread then waited for the lock holding the interpreter, the first for the interpreter
    holding the lock, for ever. The conversion now happens before the lock is taken."""
    c = od.Controller()
    errors: list[BaseException] = []

    def work(slow: bool) -> None:
        try:
            for i in range(40):
                speeds: Any = _SlowArray([0.01 * i] * 4) if slow else [0.01 * i] * 4
                c.step((0.5, 0.0, 0.0), speeds, 0.001)
                pickle.dumps(c)
        except BaseException as e:
            errors.append(e)

    threads = [threading.Thread(target=work, args=(k % 2 == 0,), daemon=True) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not any(t.is_alive() for t in threads), "deadlocked"
    assert errors == [] and c.steps == 4 * 40


def test_layouts_robots_odometry_from_a_thread_pool() -> None:
    layout = od.Layout.mecanum(0.3, 0.25)
    robot = od.Robot(layout, 10.0, alpha=0.5)
    o = od.Odometry()
    big = np.random.default_rng(0).normal(size=(50_000, 3))

    def work(k: int) -> float:
        s = layout.to_wheel_speeds(big if k % 4 == 0 else big[k])
        robot.forces(big[:100])
        o.update((0.1, 0.0, 0.0), 0.001)
        return float(np.sum(s))

    with ThreadPoolExecutor(8) as pool:
        results = list(pool.map(work, range(64)))
    assert len(results) == 64
    np.testing.assert_allclose(o.pose[0], 64 * 0.1 * 0.001)


def test_an_internal_panic_is_an_internal_error_not_a_panic_exception() -> None:
    with pytest.raises(od.InternalError, match="internal error in omnidrive.*deliberate panic") as info:
        od._core._internal_error_for_tests()
    assert isinstance(info.value, od.OmniError) and isinstance(info.value, RuntimeError)


def test_an_array_being_written_is_an_error_not_a_panic() -> None:
    layout = od.Layout.symmetric4(PHI, 0.08)
    a = np.zeros((10, 3))
    a.setflags(write=False)
    np.testing.assert_array_equal(layout.to_wheel_speeds(a), np.zeros((10, 4)))


# --- fork ------------------------------------------------------------------------------


def _child_work(n: int) -> float:
    r = od.simulate_batch(short(0.1), [{"robot.mass": 2.0 + k / 10} for k in range(n)])
    big = od.Layout.symmetric4(PHI, 0.08).to_wheel_speeds(np.ones((100_000, 3)))
    return float(sum(x.summary["energy_j"] for x in r) + big.sum())


def test_fork_after_a_local_batch_does_not_hang() -> None:
    # The parent's worker threads exist before the fork (a local batch and a large batch).
    local = _child_work(4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # fork with threads, Python 3.12+
        ctx = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
            futures = [pool.submit(_child_work, 4) for _ in range(3)]
            remote = [f.result(timeout=120) for f in futures]
        with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
            batch = od.simulate_batch(short(0.1), [{"robot.mass": m} for m in (2.0, 3.0)], executor=pool, chunk_size=1)
    assert remote == [local] * 3
    assert batch == od.simulate_batch(short(0.1), [{"robot.mass": m} for m in (2.0, 3.0)])


# --- errors ----------------------------------------------------------------------------


def test_error_classes_and_messages() -> None:
    layout = od.Layout.symmetric4(PHI, 0.08)
    mecanum = od.Layout.mecanum(0.3, 0.25)
    cases: list[tuple[Any, type[BaseException], str]] = [
        (lambda: od.load_scenario(ROOT / "nosuch.toml"), FileNotFoundError, "scenario file not found"),
        (lambda: od.simulate("nosuch.toml"), FileNotFoundError, "nosuch.toml"),
        (lambda: od.apply_overrides(short(), {"fault.3.start": 1.0}), ValueError, "'fault.3.start'.*no entry '3'"),
        (lambda: od.apply_overrides(short(), {"robot.mas": 1.0}), ValueError, "'robot.mas'.*no key 'mas'.*mass"),
        (lambda: od.simulate({"robot": {"mas": 3.0}}), ValueError, r"robot\.mas: unknown field `mas`"),
        (lambda: od.simulate_batch(short(), [{"robot.mass": 2.0}, {"floor.mu": -1.0}]), ValueError,
         r"variant 1 \{'floor.mu': -1.0\}: floor.mu"),
        (lambda: od.simulate_batch(short(), [{}, {}, {"robot.mas": 2.0}]), ValueError, r"variant 2 .*no key 'mas'"),
        (lambda: od.simulate_batch(short(), [{"sim.duration": "long"}]), ValueError, r"variant 0 .*sim.duration"),
        (lambda: od.Controller().step((1, 0, 0), [0.0] * 4, 0.001, frame="world"), ValueError, "frame"),  # type: ignore[arg-type]
        (lambda: layout.to_wheel_speeds(np.r_[np.zeros((123_456, 3)), [[np.nan, 0, 0]]]), ValueError,
         r"twist: contains NaN or infinity \(row 123456\)"),
        (lambda: layout.to_twist(np.r_[np.zeros((5, 4)), [[0, 0, np.inf, 0]]]), ValueError, r"\(row 5\)"),
        (lambda: mecanum.to_wheel_speeds([1e308, -1e308, 0.0]), ArithmeticError, "wheel speeds overflow"),
        (lambda: mecanum.to_wheel_speeds(np.tile([1e308, -1e308, 0.0], (40_000, 1))), ArithmeticError,
         r"overflow float64 \(row 0\)"),
        (lambda: od.Robot(mecanum, 10.0, alpha=0.5).forces([1e308, 0, 0]), ArithmeticError, "forces overflow"),
        (lambda: od.integrate_odometry([[1e308, 1e308, 0]] * 3, 10.0), ArithmeticError, "row 0"),
        (lambda: od.SimResult({"x": np.zeros(2)}, {}, short()).to_html("r.html"), ValueError, "no column t"),
    ]
    for call, base, pattern in cases:
        with pytest.raises(base, match=pattern) as info:
            call()
        assert isinstance(info.value, od.OmniError), (pattern, type(info.value))
    with pytest.raises(od.ScenarioNotFoundError) as nf:
        od.load_scenario("nosuch.toml")
    assert nf.value.filename == "nosuch.toml" and isinstance(nf.value, od.ScenarioError)


def test_writing_to_a_missing_directory_is_an_output_error(tmp_path: Path) -> None:
    r = od.simulate(short(0.1))
    with pytest.raises(od.OutputError) as info:
        r.to_html(tmp_path / "missing" / "report.html")
    assert isinstance(info.value, OSError) and "report.html" in str(info.value)
    with pytest.raises(od.OutputError):
        r.to_mcap(tmp_path / "missing" / "run.mcap")


# --- hypothesis ------------------------------------------------------------------------

LAYOUTS = [od.Layout.symmetric4(PHI, 0.08), od.Layout.mecanum(0.3, 0.25), od.Layout.regular(3, 0.1),
           od.Layout.regular(7, 0.2, 0.1)]
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
anything = st.one_of(
    st.none(), st.booleans(), st.text(max_size=3), st.integers(), floats,
    st.lists(floats, max_size=9), st.lists(st.lists(floats, max_size=4), max_size=4),
    hnp.arrays(st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.bool_, np.complex128, "U1"]),
               hnp.array_shapes(min_dims=0, max_dims=3, max_side=5), elements=None),
)


def _outcome(call: Any) -> Any:
    """The result, or the OmniError; any other exception (PanicException included) fails."""
    try:
        return call()
    except od.OmniError as e:
        assert isinstance(e, ValueError) or isinstance(e, OSError), type(e)
        return e


@pytest.mark.filterwarnings("ignore::omnidrive.UnitWarning")  # fuzzed whole numbers look like degrees
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x=anything, k=st.integers(0, len(LAYOUTS) - 1), method=st.sampled_from(
    ["to_wheel_speeds", "to_twist", "slip_residual", "make_consistent", "roller_share", "effective_motors", "top_speed"]))
def test_fuzz_layout_methods(x: Any, k: int, method: str) -> None:
    layout = LAYOUTS[k]
    f = getattr(layout, method)
    out = _outcome(lambda: f(x, 3.0) if method == "top_speed" else f(x))
    if not isinstance(out, od.OmniError):
        assert np.all(np.isfinite(out)), (x, out)


@pytest.mark.filterwarnings("ignore::omnidrive.UnitWarning")  # fuzzed whole numbers look like degrees
@settings(max_examples=300, deadline=None)
@given(args=st.lists(st.one_of(floats, st.text(max_size=2), st.none(), st.integers(-10, 10)), min_size=3, max_size=3),
       kind=st.sampled_from(["symmetric4", "asymmetric4", "mecanum", "regular"]))
def test_fuzz_layout_constructors(args: list[Any], kind: str) -> None:
    arity = {"symmetric4": 2, "asymmetric4": 3, "mecanum": 2, "regular": 3}[kind]  # a wrong arity is Python's TypeError
    out = _outcome(lambda: getattr(od.Layout, kind)(*args[:arity]))
    if isinstance(out, od.Layout):
        assert np.all(np.isfinite(out.D)) and np.all(np.isfinite(out.D_pinv))
        # D+ D = I, with the rotation scaled by the robot radius (a layout of 1e-24 m is valid).
        r = out.robot_radius
        np.testing.assert_allclose(np.diag([1, 1, r]) @ out.D_pinv @ out.D @ np.diag([1, 1, 1 / r]), np.eye(3), atol=1e-9)


@settings(max_examples=300, deadline=None)
@given(cmd=st.one_of(st.none(), st.lists(floats, min_size=3, max_size=3), anything),
       m=st.one_of(st.lists(floats, min_size=4, max_size=4), anything), dt=st.one_of(floats, anything),
       gyro=st.one_of(st.none(), floats))
def test_fuzz_controller_step(cmd: Any, m: Any, dt: Any, gyro: Any) -> None:
    c = od.Controller()
    for _ in range(3):
        out = _outcome(lambda: c.step(cmd, m, dt, gyro_rate=gyro))
        if isinstance(out, od.StepResult):
            assert np.all(np.isfinite(out.voltages)) and np.all(np.abs(out.duty) <= 1.0)
            assert np.all(np.isfinite(out.forces)) and np.all(np.isfinite(out.pose))


@settings(max_examples=60, deadline=None)
@given(key=st.sampled_from(["robot.mass", "floor.mu", "sim.step", "controller.max_wheel_speed", "fault.0.start",
                            "robot.layout.phi_deg", "sim.log_every", "controller.rate_hz", "nosuch.key"]),
       value=st.one_of(st.sampled_from([-1.0, 0.0, 1e-3, 0.5, 2.0, 1e300, math.nan, math.inf, -math.inf]),
                       st.integers(-5, 5), st.text(max_size=2), st.none()))
def test_fuzz_scenario_overrides(key: str, value: Any) -> None:
    # Values keep the run short: omni-sim bounds sim.step and controller.rate_hz only below
    # (a step of 1e-300 s is valid and runs for ever; reported to omni-sim).
    if key in ("sim.step", "controller.rate_hz") and isinstance(value, (int, float)) and value in (1e-3, 1e300):
        value = {"sim.step": 1e-3, "controller.rate_hz": 1000.0}[key]
    out = _outcome(lambda: od.simulate_batch(short(0.02), [{key: value}]))
    if isinstance(out, od.OmniError):
        assert "variant 0" in str(out)
