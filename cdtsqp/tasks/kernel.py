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
from cdtsqp.tasks.plan import DIFFERENCE, DISTANCE, INVARIANT, POSTURE, Plan  # else: CENTERING
from cdtsqp.tasks.terms import MergedTerms, StackedTerms
from cdtsqp.tasks.trajectory_kernel import invariant_map_into, track_into

_CONJ8 = np.diag(dq.C8)  # H⁻(h) C = H⁻(h) with its columns scaled by C's diagonal
_CONJ4 = np.diag(dq.C4)

# The plan of task k: P[k] = (kind, rows, first stacked row, offset in v, slot in Js, first row in
# that slot, offset in tgt), G[k] = (gain K_k [1/s], row scale s_k, feed-forward 1/0), NC[k] = H⁻(h_des) C
# (invariant); NCd[k] = H⁻(ḣ_des) C and rate (laid out as tgt): the moving target's rate (docs/design.md §4.1).


# The kernel's fixed inputs come packed in two arrays (one numba argument each instead of ten):
# ip = [K, M, scaled, offsets of G, tgt, NC, rate, NCd, se, sn in fp, len(tgt), len(perm), P (7K), perm]
# and fp = [G, tgt, NC, rate, NCd, se, sn] (LevelKernel._pack; its arrays are views into fp).
_HEAD = 12


@njit(cache=True, nogil=True)
def _level(v, Js, theta, ip, fp, t, R, norms, off):
    """:func:`_level_of` on the packed inputs ``ip``, ``fp`` (see ``_HEAD``)."""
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
    return _level_of(v, Js, theta, P, G, tgt, NC, rate, NCd, M, ip[2] != 0, t, R, perm, se, sn, norms, off)


@njit(cache=True, nogil=True)
def _level_of(v, Js, theta, P, G, tgt, NC, rate, NCd, M, scaled, t, R, perm, se, sn, norms, off):
    """``(finite, buf, grouped)`` with ``buf = [e (M), N (M·n), Ke (M), ‖e_k‖ (k), if scaled A (M·n), f (M)]``:
    the unscaled errors and task matrices stacked, ``Ke = s_k (K_k e_k + f_k)`` and ``A = s_k N_k``
    (``G[k] = (K_k, s_k, feed-forward on)``), f_k the feed-forward of a moving target
    (docs/design.md §4.1: ``−σ H⁻(ḣ_des) C h`` for an invariant error, ``ḣ_des`` otherwise, from
    ``NCd[k] = H⁻(ḣ_des) C`` and ``rate``, laid out as ``tgt``). ``finite`` is False if any output
    is NaN or ±inf. A task k with a moving target (``R[k, 0] != 0``: a reference packed by
    tasks/trajectory_kernel.py) first gets h_des(t), ḣ_des(t) written into those inputs.
    ``grouped = [e' (M), N' (M·n)]``: e and N regrouped by ``(perm, se, sn)`` as
    tasks/grouping.py's ``_regroup`` does (its ``Grouping``), when ``perm`` is not empty (else
    empty). ``norms[off + k] = ‖e_k‖``
    too when ``off ≥ 0`` (the step's per-task norms of every level, filled in turn)."""
    n = theta.shape[0]
    K = P.shape[0]
    h, hd = np.empty(8), np.empty(8)
    for k in range(K):
        if R[k, 0] != 0.0:
            track_into(t, R[k], k, P[k, 6], G[k, 2] != 0.0, NC, NCd, tgt, rate, h, hd)
    MN = M * n
    buf = np.zeros(3 * M + MN + K + (MN if scaled else 0))
    e = buf[:M]
    N = buf[M:M + MN].reshape(M, n)
    Ke = buf[M + MN:2 * M + MN]
    err = buf[2 * M + MN:2 * M + MN + K]
    F = buf[buf.shape[0] - M:]
    for k in range(K):
        kind, m, r0, vo, slot, jr, to = P[k, 0], P[k, 1], P[k, 2], P[k, 3], P[k, 4], P[k, 5], P[k, 6]
        if kind == INVARIANT:  # invariant error: he = NC h, e = 1 − σ he, N = σ NC J (σ = −1 when he₀ < 0)
            he0 = 0.0
            for j in range(m):
                he0 += NC[k, 0, j] * v[vo + j]
            sign = 1.0 if he0 >= 0.0 else -1.0
            for i in range(m):
                hi = 0.0
                for j in range(m):
                    hi += NC[k, i, j] * v[vo + j]
                e[r0 + i] = (1.0 if i == 0 else 0.0) - sign * hi
                if G[k, 2] != 0.0:  # f = −σ H⁻(ḣ_des) C h = −σ vec(h* ḣ_des)
                    fi = 0.0
                    for j in range(m):
                        fi += NCd[k, i, j] * v[vo + j]
                    F[r0 + i] = -sign * fi
                for j in range(m):
                    a = sign * NC[k, i, j]
                    if a != 0.0:
                        for c in range(n):
                            N[r0 + i, c] += a * Js[slot, jr + j, c]
        elif kind == DIFFERENCE:  # translation: e = p_des − p, N = J_p
            for i in range(m):
                e[r0 + i] = tgt[to + i] - v[vo + i]
                if G[k, 2] != 0.0:
                    F[r0 + i] = rate[to + i]
                for c in range(n):
                    N[r0 + i, c] = Js[slot, jr + i, c]
        elif kind == DISTANCE:  # squared distance: e = d²_des − ‖p‖², N = 2 pᵀ J_p
            d2 = 0.0
            for j in range(4):
                p = v[vo + j]
                d2 += p * p
                if p != 0.0:
                    for c in range(n):
                        N[r0, c] += p * Js[slot, jr + j, c]
            for c in range(n):
                N[r0, c] *= 2.0
            e[r0] = tgt[to] - d2
            if G[k, 2] != 0.0:
                F[r0] = rate[to]
        elif kind == POSTURE:  # posture: e = Θ_des − Θ, N = I
            for i in range(n):
                e[r0 + i] = tgt[to + i] - theta[i]
                N[r0 + i, i] = 1.0
                if G[k, 2] != 0.0:
                    F[r0 + i] = rate[to + i]
        else:  # CENTERING: joint-limit centring: d = Θ − Θ̄, e = −½ d·d, N = dᵀ
            s = 0.0
            for c in range(n):
                d = theta[c] - tgt[to + c]
                s += d * d
                N[r0, c] = d
            e[r0] = -0.5 * s
        gain, sw = G[k, 0], G[k, 1]
        acc = 0.0
        for i in range(r0, r0 + m):
            acc += e[i] * e[i]
            Ke[i] = sw * (gain * e[i] + F[i]) if scaled else gain * e[i] + F[i]
        err[k] = np.sqrt(acc)
        if off >= 0:
            norms[off + k] = err[k]
    total = 0.0
    for i in range(2 * M + MN + K):
        total += buf[i]
    if scaled:
        A = buf[2 * M + MN + K:2 * M + 2 * MN + K].reshape(M, n)
        for k in range(K):
            sw = G[k, 1]
            for i in range(P[k, 2], P[k, 2] + P[k, 1]):
                for c in range(n):
                    A[i, c] = sw * N[i, c]
    grouped = np.empty(M + MN if perm.shape[0] > 0 else 0)
    if perm.shape[0] > 0:
        for i in range(M):
            p = perm[i]
            grouped[i] = se[i] * e[p]
            for c in range(n):
                grouped[M + i * n + c] = sn[i] * N[p, c]
    return np.isfinite(total), buf, grouped


_NO_NORMS = np.zeros(0)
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
        finite, buf, grouped = _level(tick[0], tick[1], theta, self._ip, self._fp, float(t), self._R,
                                      _NO_NORMS if norms is None else norms, -1 if norms is None else off)
        if not finite:
            return None
        sl_ke, sl_A, sl_err = self._slices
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
                    e[a:b] += out.buf[out.buf.shape[0] - M + a:out.buf.shape[0] - M + b] / gain
        return StackedTerms.of_blocks(e, N, self._bounds, self._blocks, self._heads)


def _invariant_map(h: np.ndarray) -> np.ndarray:
    """``H⁻(h) C`` for a dual quaternion (8) or a quaternion (4): ``vec(y* h) = H⁻(h) C vec(y)``."""
    if h.shape[0] == 8:
        return dq.hminus8(h) * _CONJ8
    return dq.hminus4(h) * _CONJ4
