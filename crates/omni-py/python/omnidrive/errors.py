"""The exceptions of omnidrive: one hierarchy under :class:`OmniError`.

Every error omnidrive raises is an :class:`OmniError`. Errors caused by a bad value are
also :class:`ValueError` (so ``except ValueError`` works), a file that does not exist is
also a :class:`FileNotFoundError`, and a file that cannot be written is also an
:class:`OSError`. The compiled core imports these classes (pyo3's ``import_exception!``),
so this module is their one definition.
"""

from __future__ import annotations


class OmniError(Exception):
    """Base class of every omnidrive error."""


class ShapeError(OmniError, ValueError):
    """An array argument has the wrong shape, dtype or type, or non-finite values (the
    message names the argument and, in a batch, the first bad row)."""


class LayoutError(OmniError, ValueError):
    """A wheel layout or robot parameter is invalid: not a number, non-finite,
    non-positive, an angle given in degrees, a rank-deficient layout."""


class ScenarioError(OmniError, ValueError):
    """A scenario (TOML file, dict or override) is invalid or could not be run; the
    message names the key and, in a batch, the variant."""


class ControllerError(OmniError, ValueError):
    """A bad argument to :class:`omnidrive.Controller` (an unknown frame, a wrong mask)."""


class NumericOverflowError(OmniError, ValueError, ArithmeticError):
    """A finite input whose result does not fit in a float64 (a twist of 1e308 m/s):
    omnidrive raises instead of returning infinity or NaN. The message names the row."""


class ScenarioNotFoundError(FileNotFoundError, ScenarioError):
    """A scenario file that does not exist (also a :class:`FileNotFoundError`)."""


class ParamsNotFoundError(FileNotFoundError, LayoutError):
    """A ROS 2 parameter file that does not exist (also a :class:`FileNotFoundError`)."""


class BagError(OmniError, ValueError):
    """A ROS 2 bag that cannot be read as a robot's log (:func:`omnidrive.ros2.read_bag`): a
    topic it does not have or of another type, a wheel joint missing from a joint state,
    header stamps that do not increase, a pose without a usable covariance; the message names
    the topic or the joint."""


class BagNotFoundError(FileNotFoundError, BagError):
    """A ROS 2 bag that does not exist (also a :class:`FileNotFoundError`)."""


class OutputError(OSError, OmniError):
    """A file omnidrive was asked to write could not be written (also an :class:`OSError`)."""


class InternalError(OmniError, RuntimeError):
    """A failure inside omnidrive itself (a bug: please report it). The compiled core turns
    any internal panic into this error, so no ``PanicException`` ever reaches Python."""


class PlanningError(OmniError, ValueError):
    """A motion plan that cannot be made (:class:`omnidrive.Planner`): the envelope leaves
    no way to the goal (too many motors failed, a start moving and turning faster than the
    planner handles), a start or goal beyond 1e6, a margin outside [0, 0.9], or a goal
    twist that turns (every plan ends with no turn rate)."""


class MissingDependencyError(OmniError, ImportError):
    """A feature needs an optional package that is not installed (pandas or polars for
    DataFrames, robotpy-wpimath for the WPILib types); also an :class:`ImportError`. The
    message names the package and omnidrive's extra that installs it."""


class UnitWarning(UserWarning):
    """An angle given in radians that looks like degrees: a whole number from 3 to 360 that is
    not a plausible radian value of its argument (``Layout.symmetric4(5)``, ``Odometry([0, 0,
    90])``, ``effective_motors(90)``). Give the ``_deg`` keyword (``phi_deg=5``) for degrees,
    or ``numpy.radians``; docs/PYTHON.md lists the rule per argument."""


class BagWarning(UserWarning):
    """A ROS 2 bag read with some of its messages left out (:func:`omnidrive.ros2.read_bag`):
    pose fixes that no wheel sample delivers (received after the last joint state, or
    captured after the last wheel sample was read); the message gives the count."""


class CalibrationWarning(UserWarning):
    """A wheel calibration (:func:`omnidrive.calibrate`) that cannot be trusted: too few
    reference windows were used, or a wheel's uncertainty exceeds both its correction and the
    tolerance. The fit is still returned; drive as ``scenarios/calibration_drive.toml`` does
    (every direction, turning) for one that calibrates."""


__all__ = [
    "BagError",
    "BagNotFoundError",
    "BagWarning",
    "CalibrationWarning",
    "ControllerError",
    "InternalError",
    "LayoutError",
    "MissingDependencyError",
    "NumericOverflowError",
    "OmniError",
    "OutputError",
    "ParamsNotFoundError",
    "PlanningError",
    "ScenarioError",
    "ScenarioNotFoundError",
    "ShapeError",
    "UnitWarning",
]
