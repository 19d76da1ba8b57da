"""One priority level's tasks, evaluated and stacked in one compiled call (docs/design.md §4).

The per-tick form of ``[task.terms(c, Θ) for task in level]`` followed by
:meth:`cdtsqp.control.assembly.LevelStack.fill`: for a level whose every task has a
:class:`~cdtsqp.tasks.plan.Plan` (``Task.plan``: CDTS primitives, posture, joint-limit
centring), every task's error and task matrix, their norms and the level merged into one task —
``N = [s_k N_k]``, ``e = [s_k K_k e_k]``, gain 1, weight 1, with ``s_k = √w_k`` for a controller
that weights its rows, else 1, the form ``LevelStack.fill`` takes as it is — come out of one
numba call on the tick arrays ``(v, Js)`` of :func:`cdtsqp.cdts.kernel._tick_into`
(``TICK_LAYOUT`` says where each quantity is). The targets are arrays passed to that call, so a
new target is written in place (:meth:`LevelKernel.retarget`). ``tests/test_level_kernel.py``
checks it against the Python path.

A task without a plan (manipulability, user subclasses), a negative weight or a tick without
complete arrays (``P(x_r) = −1``) leaves its level to the Python path; so does a non-finite
result, so the controllers' own checks report it.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from cdtsqp import dq
from cdtsqp.cdts.kernel import TICK_LAYOUT
from cdtsqp.jit import njit
from cdtsqp.tasks.base import Task
from cdtsqp.tasks.level_eval import level_of
from cdtsqp.tasks.plan import INVARIANT, Plan
from cdtsqp.tasks.terms import MergedTerms, StackedTerms
from cdtsqp.tasks.trajectory_kernel import invariant_map_into

_CONJ8 = np.diag(dq.C8)  # H⁻(h) C = H⁻(h) with its columns scaled by C's diagonal
_CONJ4 = np.diag(dq.C4)

# The kernel's fixed inputs come packed in two arrays (one numba argument each instead of ten):
# ip = [K, M, scaled, offsets of G, tgt, NC, rate, NCd, se, sn in fp, len(tgt), len(perm), P (7K), perm]
# and fp = [G, tgt, NC, rate, NCd, se, sn] (LevelKernel._pack; its arrays are views into fp).
_HEAD = 12


@njit(cache=True, nogil=True)
def buf_size(ip, n):
    """Length of the buffer :func:`~cdtsqp.tasks.level_eval.level_of` writes for packed inputs ``ip``, n joints."""
    K, M, scaled, npm = ip[0], ip[1], ip[2] != 0, ip[11]
    return 3 * M + M * n + K + (M * n if scaled else 0) + (M + M * n if npm > 0 else 0)


@njit(cache=True, nogil=True)
def _level(v, Js, theta, ip, fp, t, R, norms, off):
    """``(finite, buf)``: :func:`~cdtsqp.tasks.level_eval.level_of` on the packed inputs (see ``_HEAD``)."""
    buf = np.zeros(buf_size(ip, theta.shape[0]))
    return _level_into(v, Js, theta, ip, fp, t, R, norms, off, buf), buf


@njit(cache=True, nogil=True)
def _levels2(v, Js, theta, ip0, fp0, R0, ip1, fp1, R1, t, norms, off0, off1):
    """``(finite₀, finite₁, buf)``: two levels' :func:`_level` in one call, their buffers one after
    the other in ``buf`` (level 0's :func:`buf_size` first)."""
    s0 = buf_size(ip0, theta.shape[0])
    buf = np.zeros(s0 + buf_size(ip1, theta.shape[0]))
    f0 = _level_into(v, Js, theta, ip0, fp0, t, R0, norms, off0, buf[:s0])
    return f0, _level_into(v, Js, theta, ip1, fp1, t, R1, norms, off1, buf[s0:]), buf


@njit(cache=True, nogil=True)
def _level_into(v, Js, theta, ip, fp, t, R, norms, off, buf):
    """``finite``: :func:`~cdtsqp.tasks.level_eval.level_of` of the packed inputs into ``buf``."""
    K, M, nt, npm = ip[0], ip[1], ip[10], ip[11]
    P = ip[_HEAD:_HEAD + 7 * K].reshape(K, 7)
    perm = ip[_HEAD + 7 * K:_HEAD + 7 * K + npm]
    G = fp[ip[3]:ip[3] + 3 * K].reshape(K, 3)
    tgt = fp[ip[4]:ip[4] + nt]
    NC = fp[ip[5]:ip[5] + 64 * K].reshape(K, 8, 8)
    rate = fp[ip[6]:ip[6] + nt]
    NCd = fp[ip[7]:ip[7] + 64 * K].reshape(K, 8, 8)
    se = fp[ip[8]:ip[8] + npm]
    sn = fp[ip[9]:ip[9] + npm]
    return level_of(v, Js, theta, P, G, tgt, NC, rate, NCd, M, ip[2] != 0, t, R, perm, se, sn, norms, off, buf)


_NO_NORMS = np.zeros(0)
_EMPTY = np.zeros(0)  # (LevelOut.grouped of a level without a Grouping)
_new = tuple.__new__  # (the NamedTuples below built without their Python-level __new__: the same objects)


class LevelOut(NamedTuple):
    """One level at one tick."""

    merged: MergedTerms | None  # the whole level as one task: N = [s_k N_k], e = [s_k K_k e_k], gain 1, weight 1
    err: np.ndarray  # (k,) ‖e_k‖ per task, in the level's order
    buf: np.ndarray  # the kernel's output (LevelKernel.split reads the tasks' own e and N from it)
    grouped: np.ndarray  # [e' (M), N' (M·n)] of the kernel's Grouping, or empty (Grouping.__call__)


def _plans(tasks: Sequence[Task], n: int) -> list[Plan] | None:
    """Every task's plan, or None when one has none (or reads what the tick does not hold)."""
    plans = []
    for t in tasks:
        if t.weight < 0 or not math.isfinite(t.weight) or not math.isfinite(t.gain):
            return None
        p = t.plan(n)
        if p is None or (p.reads is not None and p.reads not in TICK_LAYOUT):
            return None
        plans.append(p)
    return plans


class LevelKernel:
    """The compiled evaluation of one level's tasks for an ``n``-joint robot; ``weighted``: rows
    scaled by √w (the QP's least-squares form) instead of 1 (the closed form).

    The targets are inputs of the compiled call (arrays this object owns), not constants of it:
    :meth:`retarget` writes a task's new target in place, so a target may change every tick."""

    def __init__(self, tasks: Sequence[Task], plans: Sequence[Plan], n: int, weighted: bool):
        self.n = n
        P, G, NC, tgt = [], [], np.zeros((len(tasks), 8, 8)), []
        r0 = 0
        for k, (t, p) in enumerate(zip(tasks, plans)):
            voff, slot, jrow = TICK_LAYOUT[p.reads] if p.reads is not None else (0, 0, 0)
            if p.kind == INVARIANT:
                NC[k, :p.rows, :p.rows] = p.NC if p.NC is not None else _invariant_map(np.asarray(p.target, dtype=float))
            P.append((p.kind, p.rows, r0, voff, slot, jrow, sum(len(x) for x in tgt)))
            tgt.append(np.zeros(0) if p.kind == INVARIANT else np.asarray(p.target, dtype=float).ravel())
            sw = math.sqrt(t.weight) if weighted else 1.0
            G.append((t.gain, sw, 0.0))
            r0 += p.rows
        self.M = r0
        self._P = np.array(P, dtype=np.int64).reshape(-1, 7)
        self._G = np.array(G, dtype=float).reshape(-1, 3)
        self._tgt = np.concatenate(tgt) if tgt else np.zeros(0)
        self._NC = NC
        self._NCd = np.zeros_like(NC)  # H⁻(ḣ_des) C of a moving invariant target (set_reference)
        self._rate = np.zeros_like(self._tgt)  # ḣ_des of a moving difference/distance/posture target
        self._ff = False  # some task has its feed-forward on (split then adds f / K to its e)
        self._R = np.zeros((len(tasks), 1))  # packed moving targets, one row per task (install)
        self._installed: list[np.ndarray | None] = [None] * len(tasks)
        self._plans = list(plans)
        self._scaled = bool(weighted and any(g[1] != 1.0 for g in G))
        self._rows = [(int(p[2]), int(p[2] + p[1])) for p in P]
        self._bounds = np.array([a for a, _ in self._rows] + [r0], dtype=np.int64)  # (StackedTerms)
        self._meta = [(t.name, float(t.gain), float(t.weight), int(t.dof)) for t in tasks]
        self._heads = [(m[0], a, b, *m[1:]) for (a, b), m in zip(self._rows, self._meta)]  # (StackedTerms.of_blocks)
        self._blocks = np.array([m[2] for m in self._meta] + [m[1] for m in self._meta] + [m[3] for m in self._meta],
                                dtype=float)  # (StackedTerms.meta)
        # the merged level's rank: a zero-weight task adds rows of zeros, no rank
        self.dof = sum(int(t.dof) for t in tasks if t.weight > 0 or not weighted)
        self.name = "+".join(t.name for t in tasks)
        M, MN, K = r0, r0 * n, len(tasks)  # where _level writes Ke, the merged N and the norms
        self._slices = (slice(M + MN, 2 * M + MN),
                        slice(2 * M + MN + K, 2 * M + 2 * MN + K) if self._scaled else slice(M, M + MN),
                        slice(2 * M + MN, 2 * M + MN + K))
        self._shape = (M, n)
        self._grouping = (np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))  # (perm, se, sn): Grouping
        self._pack()

    def _pack(self) -> None:
        """(Re)build the packed inputs ``_ip``, ``_fp`` of :func:`_level`; ``_G``, ``_tgt``, ``_NC``,
        ``_rate``, ``_NCd`` become views into ``_fp`` (their values kept), so writes reach the kernel."""
        perm, se, sn = self._grouping
        K, nt = self._P.shape[0], self._tgt.shape[0]
        parts = [self._G.ravel(), self._tgt, self._NC.ravel(), self._rate, self._NCd.ravel(), se, sn]
        offs = np.cumsum([0] + [p.shape[0] for p in parts])
        fp = np.concatenate(parts).astype(float)
        head = [K, self.M, int(self._scaled), *offs[:7], nt, perm.shape[0]]
        self._ip = np.concatenate([np.array(head, dtype=np.int64), self._P.ravel(), perm]).astype(np.int64)
        self._fp = fp
        MN = self.M * self.n  # where level_of writes the feed-forward f and the grouped level
        self._f0 = 2 * self.M + MN + K + (MN if self._scaled else 0)
        self._gsl = slice(self._f0 + self.M, self._f0 + 2 * self.M + MN) if perm.shape[0] else None
        self._size = int(buf_size(self._ip, self.n))
        self._G = fp[offs[0]:offs[1]].reshape(K, 3)
        self._tgt = fp[offs[1]:offs[2]]
        self._NC = fp[offs[2]:offs[3]].reshape(K, 8, 8)
        self._rate = fp[offs[3]:offs[4]]
        self._NCd = fp[offs[4]:offs[5]].reshape(K, 8, 8)

    def regroup(self, perm: np.ndarray, se: np.ndarray, sn: np.ndarray) -> None:
        """From now on every call also regroups the level's rows as ``(perm, se, sn)`` (tasks/grouping.py)."""
        self._grouping = (perm, se, sn)
        self._pack()

    @classmethod
    def build(cls, tasks: Sequence[Task], n: int, weighted: bool) -> LevelKernel | None:
        """The kernel of a level, or None when a task has no plan (see the module doc)."""
        plans = _plans(tasks, n) if tasks else None
        return None if plans is None else cls(tasks, plans, n, weighted)

    def retarget(self, k: int, task: Task) -> bool:
        """Write task ``k``'s new target into the kernel's inputs; False (nothing written) if
        ``task`` is not the same kind of task with the same gain and weight (rebuild then)."""
        p, old, meta = task.plan(self.n), self._plans[k], self._meta[k]
        if p is None or p.kind != old.kind or p.rows != old.rows or p.reads != old.reads or \
                task.name != meta[0] or task.gain != meta[1] or task.weight != meta[2] or task.dof != meta[3]:
            return False
        if p.kind == INVARIANT:
            if p.NC is not None:
                self._NC[k, :p.rows, :p.rows] = p.NC
            else:  # H⁻(h_des) C written in place, compiled (the task builds its own only if read)
                invariant_map_into(p.target, self._NC, k, p.rows)
        else:
            to = int(self._P[k, 6])
            self._tgt[to:to + p.target.size] = p.target.ravel()
        self._plans[k] = p
        if self._installed[k] is not None:  # a new task: no moving target ...
            self._R[k, 0] = 0.0
            self._installed[k] = None
        if self._G[k, 2] != 0.0:  # ... and no feed-forward until told so
            self._G[k, 2] = 0.0
            self._ff = bool(self._G[:, 2].any())
        return True

    def set_reference(self, k: int, h: np.ndarray, rate: np.ndarray | None) -> None:
        """Task ``k`` tracks ``h`` (its target coefficients) from this tick on, with feed-forward
        from ``rate`` = ḣ_des [unit/s] (None: off). In place, no rebuild (docs/design.md §4.1)."""
        p = self._plans[k]
        m = p.rows
        if p.kind == INVARIANT:
            self._NC[k, :m, :m] = _invariant_map(h)
            if rate is not None:
                self._NCd[k, :m, :m] = _invariant_map(rate)
        else:
            to = int(self._P[k, 6])
            self._tgt[to:to + m] = h
            if rate is not None:
                self._rate[to:to + m] = rate
        on = 0.0 if rate is None else 1.0
        if self._G[k, 2] != on:
            self._G[k, 2] = on
            self._ff = bool(self._G[:, 2].any())

    def install(self, k: int, row: np.ndarray, feedforward: bool) -> None:
        """Task ``k`` tracks the reference packed in ``row`` (tasks/trajectory_kernel.py): from now
        on every call evaluates it at its time t inside the compiled call, with the feed-forward
        when ``feedforward``. No rebuild; :meth:`retarget` (a new task) removes it."""
        if row.size > self._R.shape[1]:
            R = np.zeros((self._R.shape[0], row.size))
            R[:, :self._R.shape[1]] = self._R
            self._R = R
        self._R[k, :row.size] = row
        self._R[k, row.size:] = 0.0
        self._installed[k] = row
        self._G[k, 2] = 1.0 if feedforward else 0.0
        self._ff = bool(self._G[:, 2].any())

    def installed(self, k: int) -> np.ndarray | None:
        """The packed reference task ``k`` tracks, or None."""
        return self._installed[k]

    def __call__(self, tick: tuple[np.ndarray, np.ndarray], theta: np.ndarray, t: float = 0.0,
                 merged: bool = True, norms: np.ndarray | None = None, off: int = 0) -> LevelOut | None:
        """The level at Θ [rad] from the tick arrays ``(v, Js)``, moving targets at time t [s];
        None if a value is not finite. ``merged`` False: no merged task (a lower level, which the
        controllers read task by task or grouped). ``norms``: ‖e_k‖ also written to ``norms[off + k]``."""
        finite, buf = _level(tick[0], tick[1], theta, self._ip, self._fp, float(t), self._R,
                             _NO_NORMS if norms is None else norms, -1 if norms is None else off)
        return self._out(finite, buf, merged)

    def pair(self, lower: LevelKernel, tick: tuple[np.ndarray, np.ndarray], theta: np.ndarray, t: float,
             norms: np.ndarray | None, offs: Sequence[int]) -> list[LevelOut | None]:
        """``[self(tick, θ, t, True, norms, offs[0]), lower(tick, θ, t, False, norms, offs[1])]`` in one
        compiled call (a two-level step's tick), the same outputs bit for bit."""
        no = norms is None
        f0, f1, buf = _levels2(tick[0], tick[1], theta, self._ip, self._fp, self._R, lower._ip, lower._fp, lower._R,
                               float(t), _NO_NORMS if no else norms, -1 if no else offs[0], -1 if no else offs[1])
        s = self._size
        return [self._out(f0, buf[:s], True), lower._out(f1, buf[s:], False)]

    def _out(self, finite: bool, buf: np.ndarray, merged: bool) -> LevelOut | None:
        if not finite:
            return None
        sl_ke, sl_A, sl_err = self._slices
        grouped = _EMPTY if self._gsl is None else buf[self._gsl]
        if not merged:
            return _new(LevelOut, (None, buf[sl_err], buf, grouped))
        one = _new(MergedTerms, (self.name, buf[sl_ke], buf[sl_A].reshape(self._shape), 1.0, 1.0, self.dof))
        return _new(LevelOut, (one, buf[sl_err], buf, grouped))

    def split(self, out: LevelOut) -> StackedTerms:
        """Each task's own TaskTerms (views into ``out``), as ``task.terms`` gives them."""
        M, n = self.M, self.n
        e, N = out.buf[:M], out.buf[M:M + M * n].reshape(M, n)
        if self._ff:  # the controller sees K (e + f/K) = K e + f (docs/design.md §4.1)
            e = e.copy()
            for k, ((a, b), (_, gain, _, _)) in enumerate(zip(self._rows, self._meta)):
                if self._G[k, 2] != 0.0:
                    e[a:b] += out.buf[self._f0 + a:self._f0 + b] / gain
        return StackedTerms.of_blocks(e, N, self._bounds, self._blocks, self._heads)


def _invariant_map(h: np.ndarray) -> np.ndarray:
    """``H⁻(h) C`` for a dual quaternion (8) or a quaternion (4): ``vec(y* h) = H⁻(h) C vec(y)``."""
    if h.shape[0] == 8:
        return dq.hminus8(h) * _CONJ8
    return dq.hminus4(h) * _CONJ4
