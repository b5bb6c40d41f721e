"""Turning any array-like into the contiguous float64 batches the compiled core takes."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import ShapeError

FloatArray = npt.NDArray[np.float64]


def as_float(x: Any, name: str) -> FloatArray:
    """Any real array-like as float64, finite; the message names the argument."""
    try:
        a = np.asarray(x)
    except Exception as e:  # ragged lists and the like
        raise ShapeError(f"{name}: not an array of numbers ({e})") from e
    if a.dtype == np.bool_ or a.dtype.kind not in "iuf":
        raise ShapeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    a = np.array(a, dtype=np.float64, order="C")  # a C-contiguous copy; keeps 0-d scalars 0-d
    if not np.all(np.isfinite(a)):
        raise ShapeError(f"{name}: contains NaN or infinity")
    return a


def as_batch(x: Any, width: int, name: str) -> tuple[FloatArray, bool]:
    """A sample ``(width,)`` or a batch ``(k, width)`` as a ``(k, width)`` array, and whether
    the input was a single sample."""
    a = as_float(x, name)
    if a.ndim == 1 and a.shape[0] == width:
        return a.reshape(1, width), True
    if a.ndim == 2 and a.shape[1] == width:
        return a, False
    raise ShapeError(f"{name}: expected shape ({width},) or (k, {width}), got {a.shape}")


def as_vector(x: Any, n: int, name: str) -> FloatArray:
    """A scalar broadcast to ``(n,)`` or an array of exactly ``(n,)``."""
    a = as_float(x, name)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise ShapeError(f"{name}: expected a number or shape ({n},), got {a.shape}")
    return a


def unbatch(out: FloatArray, single: bool) -> FloatArray:
    """The shape matching the input: drop the batch axis for a single sample."""
    return out[0] if single else out
