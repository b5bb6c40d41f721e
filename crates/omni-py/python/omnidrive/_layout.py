"""Layouts and robots: the coupling matrices and everything computed from them."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from ._arrays import FloatArray, as_batch, as_float, as_vector, unbatch
from .errors import LayoutError, ShapeError


def _headings(direction: Any) -> tuple[FloatArray, bool]:
    a = as_float(direction, "direction")
    if a.ndim == 0:
        return a.reshape(1), True
    if a.ndim == 1:
        return a, False
    raise ShapeError(f"direction: expected a heading in rad or a (k,) array, got shape {a.shape}")


class Layout:
    """A validated layout of 3 to 8 Swedish wheels (omni or mecanum).

    Body frame x forward, y left, counter-clockwise positive; twists ``(vx, vy, omega)``
    in m/s and rad/s; wheel speeds are rim speeds in m/s along each wheel's drive
    direction; angles in radians. ``Layout(axis_angles, distances, roller_angles)`` builds
    the paper's radial wheels: motor axes at ``axis_angles`` from the x axis.
    """

    _inner: _core.Layout

    def __init__(self, axis_angles: Any, distances: Any = 1.0, roller_angles: Any = 0.0) -> None:
        axis = as_float(axis_angles, "axis_angles")
        if axis.ndim != 1:
            raise ShapeError(f"axis_angles: expected shape (n,), got {axis.shape}")
        n = axis.shape[0]
        self._inner = _core.Layout.radial(
            list(axis), list(as_vector(distances, n, "distances")), list(as_vector(roller_angles, n, "roller_angles"))
        )

    @classmethod
    def _wrap(cls, inner: _core.Layout) -> Layout:
        obj = cls.__new__(cls)
        obj._inner = inner
        return obj

    @classmethod
    def from_wheels(cls, positions: Any, drive_angles: Any, roller_angles: Any = 0.0) -> Layout:
        """Wheels at ``positions`` ((n, 2), m) driving along ``drive_angles`` (rad)."""
        p = as_float(positions, "positions")
        if p.ndim != 2 or p.shape[1] != 2:
            raise ShapeError(f"positions: expected shape (n, 2), got {p.shape}")
        n = p.shape[0]
        d = as_vector(drive_angles, n, "drive_angles")
        r = as_vector(roller_angles, n, "roller_angles")
        return cls._wrap(_core.Layout.from_wheels(list(p[:, 0]), list(p[:, 1]), list(d), list(r)))

    @classmethod
    def symmetric4(cls, phi: float, robot_radius: float = 1.0) -> Layout:
        """The paper's symmetric robot: wheels 1 front-right, 2 front-left, 3 rear-left, 4 rear-right."""
        return cls._wrap(_core.Layout.symmetric4(float(phi), float(robot_radius)))

    @classmethod
    def asymmetric4(cls, phi: float, theta: float, robot_radius: float = 1.0) -> Layout:
        """The paper's asymmetric robot: front motor axes at ``phi``, rear at ``theta``."""
        return cls._wrap(_core.Layout.asymmetric4(float(phi), float(theta), float(robot_radius)))

    @classmethod
    def regular(cls, n: int, robot_radius: float = 1.0, offset: float = 0.0) -> Layout:
        """``n`` radial wheels, wheel ``k`` at angle ``offset + 2 pi k / n`` (``n = 3``: kiwi)."""
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or not 3 <= n <= 8:
            raise LayoutError(f"n: expected an integer from 3 to 8, got {n!r}")
        angles = float(offset) + 2.0 * np.pi * np.arange(n) / n
        inner = _core.Layout.radial(list(angles), [float(robot_radius)] * n, [0.0] * n, float(robot_radius))
        return cls._wrap(inner)

    @classmethod
    def mecanum(cls, half_length: float, half_width: float) -> Layout:
        """Mecanum wheels FL, FR, RL, RR at (+-half_length, +-half_width), X rollers:
        wheel speeds equal WPILib's MecanumDriveKinematics."""
        return cls._wrap(_core.Layout.mecanum(float(half_length), float(half_width)))

    @property
    def n(self) -> int:
        """Number of wheels."""
        return self._inner.n

    @property
    def robot_radius(self) -> float:
        """R in m (the preset's radius, else the mean wheel distance)."""
        return self._inner.radius

    @property
    def D(self) -> FloatArray:  # noqa: N802 (the paper's name)
        """The velocity coupling matrix (n, 3): wheel speeds = D twist."""
        return self._inner.d()

    @property
    def D_pinv(self) -> FloatArray:  # noqa: N802
        """Its pseudoinverse (3, n): twist = D+ wheel speeds."""
        return self._inner.d_pinv()

    @property
    def P(self) -> FloatArray:  # noqa: N802
        """The projector I - D D+ (n, n): slip residual = P wheel speeds."""
        return self._inner.projector()

    def to_wheel_speeds(self, twist: Any) -> FloatArray:
        """Wheel speeds (m/s) for a twist (3,) or twists (k, 3)."""
        t, single = as_batch(twist, 3, "twist")
        return unbatch(self._inner.to_wheel_speeds(t), single)

    def to_twist(self, wheel_speeds: Any) -> FloatArray:
        """The least-squares twist for wheel speeds (n,) or (k, n)."""
        m, single = as_batch(wheel_speeds, self.n, "wheel_speeds")
        return unbatch(self._inner.to_twist(m), single)

    def slip_residual(self, wheel_speeds: Any) -> FloatArray:
        """``(I - D D+) m``: zero for consistent wheel speeds."""
        m, single = as_batch(wheel_speeds, self.n, "wheel_speeds")
        return unbatch(self._inner.slip_residual(m), single)

    def make_consistent(self, wheel_speeds: Any) -> FloatArray:
        """The nearest consistent wheel speeds ``D D+ m``."""
        m, single = as_batch(wheel_speeds, self.n, "wheel_speeds")
        return unbatch(self._inner.make_consistent(m), single)

    def roller_share(self, direction: Any) -> Any:
        """The share (0..1) of the motion the rollers provide along heading(s) in rad (Fig. 9)."""
        h, single = _headings(direction)
        out = self._inner.roller_share(h)
        return float(out[0]) if single else out

    def effective_motors(self, direction: Any, healthy: Any = None) -> Any:
        """Effective motors along heading(s) in rad (Fig. 4); ``healthy`` masks failed motors."""
        h, single = _headings(direction)
        mask = None if healthy is None else [bool(x) for x in np.asarray(healthy).reshape(-1)]
        out = self._inner.effective_motors(h, mask)
        return float(out[0]) if single else out

    def __repr__(self) -> str:
        return f"Layout(n={self.n}, robot_radius={self.robot_radius:g})"


class Robot:
    """A layout with a mass (kg) and ``alpha`` (``I = alpha m R^2``) or the inertia (kg m^2)."""

    def __init__(self, layout: Layout, mass: float, alpha: float | None = None, inertia: float | None = None) -> None:
        if not isinstance(layout, Layout):
            raise LayoutError(f"layout: expected an omnidrive.Layout, got {type(layout).__name__}")
        if (alpha is None) == (inertia is None):
            raise LayoutError("give exactly one of alpha and inertia")
        self.layout = layout
        self._inner = _core.Robot(layout._inner, float(mass), None if alpha is None else float(alpha),
                                  None if inertia is None else float(inertia))

    @property
    def C(self) -> FloatArray:  # noqa: N802
        """The force coupling matrix (3, n): accelerations = C forces."""
        return self._inner.c()

    @property
    def C_pinv(self) -> FloatArray:  # noqa: N802
        """Its pseudoinverse (n, 3): least-norm forces = C+ accelerations."""
        return self._inner.c_pinv()

    @property
    def inertia(self) -> float:
        """Moment of inertia, kg m^2."""
        return self._inner.inertia

    def accelerations(self, forces: Any) -> FloatArray:
        """``(ax, ay, omega_dot)`` in m/s^2 and rad/s^2 for wheel forces (n,) or (k, n) in N."""
        f, single = as_batch(forces, self.layout.n, "forces")
        return unbatch(self._inner.accelerations(f), single)

    def forces(self, accelerations: Any) -> FloatArray:
        """Least-norm wheel forces (N) for accelerations (3,) or (k, 3)."""
        a, single = as_batch(accelerations, 3, "accelerations")
        return unbatch(self._inner.forces(a), single)
