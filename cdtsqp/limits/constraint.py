"""Linear inequalities on the joint velocities, ``lower ≤ C q̇ ≤ upper``, beyond the velocity box.

The velocity box (cdtsqp/limits/velocity_box.py) is the fast special case ``C = I`` and stays
separate: it goes to the solvers as bounds. Anything else (a distance between the arms that may
not shrink faster than some speed, a Cartesian speed limit, a joint coupling) is a
:class:`Constraint`: at each tick it turns the tick's CDTS and joint positions into rows, a
:class:`LinearConstraint`, which the caller puts into ``ControlProblem.constraints``. Only the
QP path enforces them (``QpController``, see docs/design.md §5); the closed-form laws cannot
enforce inequalities and ignore them (``uses_constraints = False``).

A row's unit is that of ``C q̇`` (``C`` in [unit / (rad/s)]): "rad/s" for joint rows, "m/s" for
Cartesian speeds. ``lower`` may hold −inf and ``upper`` +inf (one-sided rows).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple, Protocol, Sequence

import numpy as np

from cdtsqp.errors import InputError
from cdtsqp.jit import njit

if TYPE_CHECKING:  # (cdtsqp.cdts imports nothing from here; the annotation alone needs it)
    from cdtsqp.cdts.space import Cdts


class LinearConstraint(NamedTuple):
    """One tick's rows ``lower ≤ C q̇ ≤ upper`` of one constraint."""

    name: str  # names the constraint in errors and fallback statuses
    C: np.ndarray  # (m, n) row matrix  [unit / (rad/s)]
    lower: np.ndarray  # (m,) lower bounds, may hold −inf  [unit]
    upper: np.ndarray  # (m,) upper bounds, may hold +inf  [unit]
    unit: str = "rad/s"  # unit of the rows C q̇
    # rows that may give way when the QP cannot satisfy everything (velocity dampers,
    # cdtsqp/control/relax.py); other rows are hard: their infeasibility gives the fallback (§5.5)
    relax: bool = False

    def checked(self, n: int | None = None) -> LinearConstraint:
        """These rows as float64 arrays, after :func:`check_rows` (raises InputError)."""
        return check_rows(self, n)


def check_rows(rows: LinearConstraint, n: int | None = None) -> LinearConstraint:
    """Validate ``rows`` for ``n`` joints (any n if None) and return them as float64 arrays.

    Raises :class:`cdtsqp.errors.InputError` naming the constraint and the field when C is not a
    finite (m, n) matrix, lower/upper are not (m,) vectors, hold NaN, or ``lower > upper``
    somewhere (also ``lower = +inf`` or ``upper = −inf``: no q̇ satisfies such a row).
    """
    src = f"constraint {rows.name!r}"
    try:
        C = np.asarray(rows.C, dtype=np.float64)
        lo = np.asarray(rows.lower, dtype=np.float64)
        hi = np.asarray(rows.upper, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(src, "C/lower/upper", "numeric arrays", str(exc)) from exc
    if C.ndim != 2 or (n is not None and C.shape[1] != n):
        want = "a 2-D (m, n) matrix" if n is None else f"a 2-D (m, {n}) matrix (one column per joint)"
        raise InputError(src, "C", want, f"shape {C.shape}")
    m = C.shape[0]
    for field, v in (("lower", lo), ("upper", hi)):
        if v.shape != (m,):
            raise InputError(src, field, f"a vector of {m} entries (one per row of C)", f"shape {v.shape}")
        if np.isnan(v).any():
            raise InputError(src, field, f"no NaN [{rows.unit}]", repr(v))
    if not np.isfinite(C).all():
        raise InputError(src, "C", "finite entries", repr(C))
    bad = ~(lo <= hi) | (lo == np.inf) | (hi == -np.inf)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(src, f"lower/upper[{i}]", f"lower ≤ upper, lower < +inf, upper > −inf [{rows.unit}]",
                         f"{lo[i]!r} / {hi[i]!r}")
    return LinearConstraint(str(rows.name), C, lo, hi, str(rows.unit), bool(rows.relax))


class Constraint(Protocol):
    """Anything that gives one tick's :class:`LinearConstraint` from the CDTS and Θ."""

    name: str
    unit: str  # unit of the rows C q̇

    def rows(self, c: Cdts, theta: np.ndarray) -> LinearConstraint:
        """The rows at this tick; ``c`` is the tick's CDTS, ``theta`` the joint positions [rad]."""
        ...


class FixedRows:
    """Rows that do not depend on the state: ``lower ≤ C q̇ ≤ upper`` at every tick.

    E.g. a joint coupling (``q̇_i − q̇_j = 0`` as lower = upper = 0), a bound on the sum of two
    joints' speeds, or a half-space that cuts through the unconstrained optimum (tests).
    Validated once here (raises InputError) on copies of the arrays (the caller's arrays may
    change afterwards; the copies stay writeable, as some solvers' bindings require).
    """

    def __init__(self, name: str, C: np.ndarray, lower: np.ndarray, upper: np.ndarray, unit: str = "rad/s"):
        rows = check_rows(LinearConstraint(name, C, lower, upper, unit))
        rows = rows._replace(C=np.array(rows.C, order="C"), lower=rows.lower.copy(), upper=rows.upper.copy())
        self.name, self.unit = rows.name, rows.unit
        self._rows = rows

    def rows(self, c: Cdts | None = None, theta: np.ndarray | None = None) -> LinearConstraint:
        """The same rows at every tick (c and theta are not read)."""
        return self._rows

    def __repr__(self) -> str:
        return f"FixedRows({self.name!r}, {self._rows.C.shape[0]} rows, unit={self.unit!r})"


class StackedRows(NamedTuple):
    """Every constraint of a tick as one block ``lower ≤ C q̇ ≤ upper`` (what the solvers take)."""

    C: np.ndarray  # (m, n)  [unit / (rad/s)], per row
    lower: np.ndarray  # (m,) may hold −inf  [unit]
    upper: np.ndarray  # (m,) may hold +inf  [unit]
    scale: np.ndarray  # (m,) ‖C_i‖₁: a change of at most δ [rad/s] per joint moves row i by ≤ δ·scale_i
    names: tuple[str, ...]  # the constraint each row belongs to
    index: np.ndarray  # (m,) int: row -> position in names
    relax: np.ndarray | None = None  # (m,) bool: rows that may be relaxed (None: none may)


@njit(cache=True, nogil=True)
def _values_ok(C: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """C finite, lower ≤ upper (no NaN), lower < +inf, upper > −inf: :func:`check_rows`'s value
    checks in one compiled pass (the per-tick path; check_rows says what is wrong)."""
    for i in range(C.shape[0]):
        lo, hi = lower[i], upper[i]
        if not (lo <= hi and lo < np.inf and hi > -np.inf):
            return False
        for j in range(C.shape[1]):
            if not np.isfinite(C[i, j]):
                return False
    return True


def _fast(r: LinearConstraint, n: int) -> bool:
    """True when r is already float64 of the right shapes with valid values (nothing to convert)."""
    C, lo, hi = r.C, r.lower, r.upper
    return (isinstance(C, np.ndarray) and isinstance(lo, np.ndarray) and isinstance(hi, np.ndarray)
            and C.dtype.type is np.float64 and lo.dtype.type is np.float64 and hi.dtype.type is np.float64
            and C.ndim == 2 and C.shape[1] == n and lo.shape == hi.shape == (C.shape[0],)
            and _values_ok(C, lo, hi))


def stack_rows(constraints: Sequence[LinearConstraint], n: int) -> StackedRows:
    """Validate (raises InputError) and stack a tick's constraints for ``n`` joints."""
    checked = [r if _fast(r, n) else check_rows(r, n) for r in constraints]
    if len(checked) == 1:
        r = checked[0]
        C, lo, hi = r.C, r.lower, r.upper
    else:
        C = np.vstack([r.C for r in checked]) if checked else np.zeros((0, n))
        lo = np.concatenate([r.lower for r in checked]) if checked else np.zeros(0)
        hi = np.concatenate([r.upper for r in checked]) if checked else np.zeros(0)
    index = np.repeat(np.arange(len(checked)), [r.C.shape[0] for r in checked])
    soft = np.array([bool(r.relax) for r in checked], dtype=bool)
    relax = soft[index] if soft.any() else None
    return StackedRows(np.ascontiguousarray(C), lo, hi, np.abs(C).sum(axis=1), tuple(r.name for r in checked), index,
                       relax)


@njit(cache=True, nogil=True)
def rows_inside(C: np.ndarray, x: np.ndarray, lower: np.ndarray, upper: np.ndarray, scale: np.ndarray,
                margin: float) -> bool:
    """``lower_i + margin·scale_i ≤ C_i x ≤ upper_i − margin·scale_i`` for every row (False for NaN)."""
    for i in range(C.shape[0]):
        acc = 0.0
        for j in range(C.shape[1]):
            acc += C[i, j] * x[j]
        tol = margin * scale[i]
        if not (acc - lower[i] >= tol and upper[i] - acc >= tol):
            return False
    return True


def worst_violation(rows: StackedRows, x: np.ndarray) -> tuple[float, int]:
    """``(v, i)``: the largest violation of a row by x, as the smallest per-joint change of q̇
    that would remove it, ``v = max_i max(lower_i − C_i x, C_i x − upper_i) / scale_i``  [rad/s]
    (≤ 0 when every row holds; inf for a violated row of zeros), and its row i."""
    Cx = rows.C @ x
    gap = np.maximum(rows.lower - Cx, Cx - rows.upper)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(rows.scale > 0, gap / np.where(rows.scale > 0, rows.scale, 1.0), np.where(gap > 0, np.inf, gap))
    if v.shape[0] == 0:
        return -np.inf, -1
    i = int(np.argmax(np.where(np.isnan(v), np.inf, v)))
    return float(v[i]) if not np.isnan(v[i]) else np.inf, i
