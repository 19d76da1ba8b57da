"""The exception hierarchy: every error a user can cause names where and what was expected."""

from __future__ import annotations


class CdtsqpError(Exception):
    """Base class of every error cdtsqp raises on purpose (the CLI turns these into exit code 2)."""


class InputError(CdtsqpError):
    """Bad user input: a file, a field in it, and what was expected there.

    Args:
        source: the file (or option, e.g. ``--q``) the bad value came from.
        field: dotted path of the field inside it (``arms.left.joints[2]``), or "" for the whole.
        expected: what a valid value looks like.
        got: what was found (short repr), optional.
    """

    def __init__(self, source: str, field: str, expected: str, got: str | None = None):
        self.source, self.field, self.expected, self.got = str(source), field, expected, got
        where = f"{self.source}" + (f", field '{field}'" if field else "")
        msg = f"{where}: expected {expected}"
        if got is not None:
            msg += f", got {got}"
        super().__init__(msg)


class RobotError(InputError):
    """A robot descriptor or model file is missing, malformed, or names unknown joints/frames."""


class SpecError(InputError):
    """A task spec (YAML) is invalid."""


class RecordingError(InputError):
    """A recording (.rrd) is missing, truncated, corrupt, or not a cdtsqp recording."""


class NumericalError(CdtsqpError):
    """A non-finite value appeared during a run (carries the tick at which it did)."""

    def __init__(self, tick: int, why: str):
        self.tick, self.why = tick, why
        super().__init__(f"non-finite value at tick {tick}: {why}")
