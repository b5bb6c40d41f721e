"""Motor-side units at the edge: wheel angular speed (rad/s) and rim speed (m/s)."""

from __future__ import annotations

import math
from typing import Any, overload

import numpy as np
import numpy.typing as npt

from .errors import LayoutError, NumericOverflowError, ShapeError

FloatArray = npt.NDArray[np.float64]


def _radius(wheel_radius: float) -> float:
    a = np.asarray(wheel_radius) if isinstance(wheel_radius, np.ndarray) else None
    plain = isinstance(wheel_radius, (int, float, np.number)) and not isinstance(wheel_radius, bool)
    if not (plain or (a is not None and a.ndim == 0 and a.dtype.kind in "iuf")):
        raise LayoutError(f"wheel_radius: expected a number, got {type(wheel_radius).__name__}")
    r = float(wheel_radius)
    if not (math.isfinite(r) and r > 0):
        raise LayoutError(f"wheel_radius: must be a finite positive number (m), got {wheel_radius!r}")
    return r


def _values(x: Any, name: str) -> FloatArray:
    a = np.asarray(x)
    if a.dtype == np.bool_ or a.dtype.kind not in "iuf":
        raise ShapeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    out = a.astype(np.float64)
    if not np.all(np.isfinite(out)):
        raise ShapeError(f"{name}: contains NaN or infinity")
    return out


def _finite(out: FloatArray, name: str, result: str) -> Any:
    """``out`` as a float or an array, or a :class:`NumericOverflowError` naming ``name`` when a
    finite input overflowed."""
    if not np.all(np.isfinite(out)):
        raise NumericOverflowError(f"{name}: the {result} overflows float64 for a finite input")
    return float(out) if out.ndim == 0 else out


@overload
def rim_speed(angular_speed: float, wheel_radius: float) -> float: ...
@overload
def rim_speed(angular_speed: npt.ArrayLike, wheel_radius: float) -> FloatArray: ...
def rim_speed(angular_speed: Any, wheel_radius: float) -> Any:
    """Rim speed (m/s) of a wheel of radius ``wheel_radius`` m turning at ``angular_speed``
    rad/s (a number or an array; a ROS 2 wheel command, say)."""
    r = _radius(wheel_radius)
    w = _values(angular_speed, "angular_speed")
    with np.errstate(over="ignore"):
        return _finite(w * r, "angular_speed", "rim speed")


@overload
def wheel_angular_speed(rim_speed: float, wheel_radius: float) -> float: ...
@overload
def wheel_angular_speed(rim_speed: npt.ArrayLike, wheel_radius: float) -> FloatArray: ...
def wheel_angular_speed(rim_speed: Any, wheel_radius: float) -> Any:
    """Wheel angular speed (rad/s) for a rim speed (m/s): omnidrive's wheel speeds divided
    by the wheel radius."""
    r = _radius(wheel_radius)
    s = _values(rim_speed, "rim_speed")
    with np.errstate(over="ignore"):
        return _finite(s / r, "rim_speed", "angular speed")
