"""The documentation tables of omnidrive's outputs, from the compiled core: every log
column with its unit, every summary key, every fault bit, every field of
:class:`omnidrive.StepResult`. ``python -m omnidrive tables`` prints them as Markdown (the
tables of ``docs/PYTHON.md``, which a test keeps equal to this output).

Wheels are numbered from 0 everywhere: wheel ``k``'s log columns end in ``_k`` (``rim_0``
... ``rim_{n-1}``), the ``slip_wheel`` column and ``StepResult.slip_wheel`` use ``-1`` for
"no wheel", and for the paper's symmetric robot wheel 0 is its wheel 1 (front-right).
"""

from __future__ import annotations

import re
from typing import Sequence

from . import _core


def log_columns() -> list[tuple[str, str, str]]:
    """``(name, unit, meaning)`` of every log column; ``_k`` stands for one column per wheel."""
    return list(_core.log_columns())


def summary_keys() -> list[tuple[str, str, str]]:
    """``(key, unit, meaning)`` of every summary key."""
    return list(_core.summary_keys())


def fault_bits() -> list[tuple[str, int, str]]:
    """``(name, value, meaning)`` of every fault bit, from omni-core."""
    return list(_core.fault_bits())


def step_fields() -> list[tuple[str, str, str, str]]:
    """``(name, type, unit, meaning)`` of every field of :class:`omnidrive.StepResult`."""
    return list(_core.StepResult.FIELDS)


def column_documented(name: str) -> bool:
    """Whether a log column has a line in :func:`log_columns` (per-wheel ones as ``_k``)."""
    generic = re.sub(r"_\d+$", "_k", name)
    return any(n in (name, generic) for n, _, _ in log_columns())


def _table(header: tuple[str, ...], rows: Sequence[tuple[str, ...]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(f"`{r[0]}`" if i == 0 else r[i] for i in range(len(r))) + " |" for r in rows]
    return "\n".join(lines)


def markdown() -> str:
    """Every table as Markdown."""
    return "\n\n".join(
        [
            "### Log columns (`SimResult.log`)\n\n"
            + _table(("column", "unit", "meaning"), log_columns()),
            "### Summary keys (`SimResult.summary`)\n\n" + _table(("key", "unit", "meaning"), summary_keys()),
            "### Fault bits (`omnidrive.Faults`)\n\n"
            + _table(("flag", "value", "meaning"), [(n, str(v), d) for n, v, d in fault_bits()]),
            "### `Controller.step` result (`omnidrive.StepResult`)\n\n"
            + _table(("field", "type", "unit", "meaning"), step_fields()),
        ]
    )
