"""What every controller reads and returns: ControlProblem, Command and the Controller protocol."""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from cdtsqp.errors import InputError
from cdtsqp.limits.constraint import LinearConstraint
from cdtsqp.tasks.terms import TaskTerms


class ControlProblem(NamedTuple):
    """What a controller sees at one tick."""

    levels: list[list[TaskTerms]]  # levels[0] = main task(s); levels[1] = secondary tasks
    lb: np.ndarray | None  # lower joint-velocity bounds from velocity_box  [rad/s] (None: not needed)
    ub: np.ndarray | None  # upper joint-velocity bounds  [rad/s] (None for controllers without uses_bounds)
    chi: float = 1.0  # χ ∈ [0, 1], blend of the two secondary tasks, eq. (9)  [1]
    # general rows lower ≤ C q̇ ≤ upper beyond the box (cdtsqp/limits/constraint.py); enforced by
    # controllers with uses_constraints (the QP), ignored by the closed form
    constraints: tuple[LinearConstraint, ...] = ()


class Command(NamedTuple):
    """A controller's answer at one tick (never non-finite)."""

    qdot: np.ndarray  # joint-velocity command (n,)  [rad/s]
    sigma_min: float  # intrinsic σ_min of the main level (level 0)  [unit of N]
    damping: float  # λ on the main level's v_min direction (λ_DLS, λ_SRI, 0)  [unit of N]
    status: str  # "ok", or the solver's status / why the fallback was used
    fallback: bool  # True when qdot is the configured fallback, not the controller's law
    solve_us: float = 0.0  # wall time inside the QP solver(s) this tick  [µs]; 0 for closed form
    iterations: int = 0  # solver iterations summed over levels (0 for closed form)



class Controller(Protocol):
    """Anything that turns a ControlProblem into a Command."""

    name: str
    uses_bounds: bool  # whether compute() reads problem.lb/ub (if not, they may be None)
    uses_constraints: bool  # whether compute() enforces problem.constraints (if not, they are ignored)
    weighted: bool  # whether it scales task rows by √w (the QP) or not (the closed form)

    def compute(self, problem: ControlProblem) -> Command: ...

    def reset(self) -> None:
        """Forget warm starts and buffers (start of a new run)."""
        ...


def check_levels(problem: ControlProblem, max_secondary: int | None = 2) -> None:
    """Raise InputError unless levels = [main (≥1 task), secondary (optional)] and χ ∈ [0, 1]."""
    lv = problem.levels
    if not lv or not lv[0]:
        raise InputError("control problem", "levels[0]", "at least one main task", repr(lv))
    if max_secondary is not None:
        if len(lv) > 2:
            raise InputError("control problem", "levels", "at most 2 levels (main, secondary)", str(len(lv)))
        if len(lv) == 2 and len(lv[1]) > max_secondary:
            raise InputError("control problem", "levels[1]", f"0 to {max_secondary} secondary tasks", str(len(lv[1])))
    if not (0.0 <= problem.chi <= 1.0):
        raise InputError("control problem", "chi", "0 ≤ χ ≤ 1", repr(problem.chi))


def zero_command(n: int, why: str) -> Command:
    """The safe command: stand still, flagged as a fallback."""
    return Command(np.zeros(n), 0.0, 0.0, why, True)
