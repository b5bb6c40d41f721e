"""``omnidrive.Faults``: the controller's fault flags as an :class:`enum.IntFlag`.

The values are omni-core's bits (``omni_core::Faults``); the test suite checks them
against the compiled core (``omnidrive.tables.fault_bits()``), so they cannot drift.
"""

from __future__ import annotations

import enum


class Faults(enum.IntFlag):
    """Fault flags of one control step (``StepResult.faults``, the log's ``faults`` column)."""

    #: The sample (measurements or dt) was not finite or not plausible: it was rejected.
    INVALID_SAMPLE = 1
    #: A command with NaN, infinity or an implausible number arrived and was ignored.
    INVALID_COMMAND = 2
    #: No command within the timeout: the robot is brought to a controlled stop.
    COMMAND_TIMEOUT = 4
    #: The healthy motors cannot produce every motion: the best possible is applied.
    DEGRADED = 8
    #: The computation produced a non-finite value; the safe command was sent.
    NON_FINITE_OUTPUT = 16
    #: Some motor voltage hit the supply limit.
    VOLTAGE_SATURATED = 32
    #: The forces were scaled down to the traction (or current) limits.
    TRACTION_LIMITED = 64
    #: The motor monitor found a failed motor this tick and dropped it from the allocation.
    MOTOR_FAILED = 128
