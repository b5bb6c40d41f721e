"""The exceptions of omnidrive: one hierarchy under :class:`OmniError`.

Errors caused by a bad value are also :class:`ValueError`, so ``except ValueError`` works.
"""


class OmniError(Exception):
    """Base class of every omnidrive error."""


class ShapeError(OmniError, ValueError):
    """An array argument has the wrong shape, dtype or non-finite values."""


class LayoutError(OmniError, ValueError):
    """A wheel layout or robot parameter is invalid (non-finite, non-positive, rank deficient)."""


class ScenarioError(OmniError, ValueError):
    """A scenario (TOML file or dict) is invalid, or could not be run."""
