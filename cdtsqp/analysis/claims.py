"""The paper's claims (§IV), one row per claim sentence, each a verdict computed from run logs.

A row is a :class:`Verdict`: the sentence, the **metric** measured (with its unit), the
**threshold** it is compared with, the **margin** below which a difference is noise, and the
outcome — "holds", "does not hold", "inconclusive" (the difference is within the margin, or the
scenario cannot test the claim) or "not evaluated" (a run is missing). Noise runs are repeated
over seeds; their spread (2 standard deviations of the paired difference) is the margin, but never
less than ``REL_MARGIN`` of the values compared (nor two control ticks for times): a 0.1 %
difference is no evidence for a claim, however repeatable.

Trajectory statistics, not extremes: the error is ``Σ_k ‖e_k‖/tol_k`` over the named tasks, the
time to 10 % and 1 % of its initial value (the first tick after which it stays below), the median
σ_min along the run. Every number is a pure function of the logs, so of the recordings.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple, Sequence

import numpy as np

from cdtsqp.analysis.metrics import run_metrics, steady_state
from cdtsqp.limits.velocity_box import velocity_box
from cdtsqp.run.anomalies import still_decaying
from cdtsqp.run.runlog import RunLog

REL_MARGIN = 0.05  # relative differences below this are too small to carry a claim  [1]
SINGULAR_SIGMA = 1e-4  # σ_min below this (= β) counts as a singular configuration  [unit of N]
UNDISTURBED = 0.05  # a null-space task may change the main error by this share of its initial value  [1]
MATCH_QDOT = 1e-6  # QP and closed form "match" if |Δq̇| stays below this  [rad/s]
BOUND_TOL = 1e-9  # a QP bound is active where q̇ is this close to it  [rad/s]
NOISE_SIGMAS = 3.0  # measured q may exceed a limit by this many noise σ ...
SOFT_STOP = 3e-3  # ... plus MuJoCo's soft-stop penetration before it counts as a violation  [rad]
LIMIT_NEAR = 0.02  # a joint "reaches its limit" within this distance (or at a stop)  [rad]
OUTCOMES = ("holds", "does not hold", "inconclusive", "not evaluated")


class Verdict(NamedTuple):
    key: str  # "2a", "3b", ...
    figure: str  # "Fig. 2" or "ours"
    claim: str  # the claim sentence
    outcome: str  # one of OUTCOMES
    metric: str  # what is measured, with its unit
    value: float | None  # the metric's value (None: not evaluated)
    threshold: str  # the rule that turns the value into the outcome
    margin: float | None  # differences within ± margin are noise
    spec: str  # the spec file that reproduces the row
    evidence: str  # the numbers, one sentence
    numbers: dict[str, Any]


# ------------------------------------------------------------------------------ statistics


def _cols(log: RunLog, tasks: Sequence[str]) -> list[int]:
    return [log.meta.task_names.index(t) for t in tasks if t in log.meta.task_names]


def normalized(log: RunLog, tasks: Sequence[str]) -> np.ndarray:
    """Σ over ``tasks`` of ‖e_k‖ / tol_k at each tick  [1] (1 = one tolerance)."""
    cols = _cols(log, tasks)
    tol = np.array([log.meta.tolerances[log.meta.task_names[j]] for j in cols])
    return (log.err[:, cols] / tol).sum(axis=1) if cols else np.zeros(log.ticks)


def time_to(log: RunLog, tasks: Sequence[str], frac: float) -> float:
    """First time after which the normalised error stays ≤ frac × its initial value  [s]; inf = never."""
    e = normalized(log, tasks)
    if e.size == 0:
        return math.inf
    above = np.flatnonzero(~(e <= frac * e[0]))
    if above.size == 0:
        return 0.0
    return math.inf if above[-1] == e.size - 1 else float((above[-1] + 1) * log.meta.dt)


def steady(log: RunLog, tasks: Sequence[str]) -> float:
    """Median normalised error over the last 10 % of the run  [1]."""
    v = steady_state(normalized(log, tasks))
    return math.inf if v is None else v


def iae(log: RunLog, tasks: Sequence[str]) -> float:
    """∫ normalised error dt  [s]."""
    return float(normalized(log, tasks).sum() * log.meta.dt)


def sigma_median(log: RunLog) -> float:
    s = np.asarray(log.sigma_min)
    s = s[np.isfinite(s)]
    return float(np.median(s)) if s.size else math.nan


def converged(log: RunLog, tasks: Sequence[str]) -> bool:
    """Every task within its tolerance at the end, and staying there (summary's converge time)."""
    m = run_metrics(log)
    return all(t.converge_time is not None for t in m.tasks if t.name in tasks)


def max_jump(log: RunLog) -> float:
    """Largest per-tick change of the command max_j |q̇_j(k+1) − q̇_j(k)|  [rad/s]."""
    return float(np.abs(np.diff(log.qdot, axis=0)).max()) if log.ticks > 1 else 0.0


def limit_margin(log: RunLog) -> float:
    """Closest approach of the measured q to a limit over the run  [rad] (< 0: past it)."""
    m = log.meta
    return float(np.min(np.minimum(log.q - m.q_min, m.q_max - log.q))) if log.ticks else math.nan


def joints_at_limits(log: RunLog, near: float = LIMIT_NEAR) -> tuple[str, ...]:
    """Joints that hit a stop or came within ``near`` of a limit."""
    m = log.meta
    close = (np.minimum(log.q - m.q_min, m.q_max - log.q) <= near) | log.at_stop
    return tuple(j for j, c in zip(m.joint_names, close.any(axis=0)) if c)


def paired(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    """Mean of a − b over seeds and its noise margin (2 σ of the differences; 0 for one seed)."""
    with np.errstate(invalid="ignore"):  # inf − inf (neither run gets there) is NaN: no difference measured
        d = np.asarray(a, float) - np.asarray(b, float)
    d = d[np.isfinite(d)] if np.isfinite(d).any() else d
    if d.size == 0:
        return math.nan, math.nan
    return float(np.mean(d)), float(2.0 * np.std(d, ddof=1)) if d.size > 1 else 0.0


# ------------------------------------------------------------------------------ the verdict rule


def decide(value: float, margin: float) -> str:
    """holds if value > margin, does not hold if value < −margin, else inconclusive."""
    if value is None or not math.isfinite(value):
        return "inconclusive" if value is None or math.isnan(value) else ("holds" if value > 0 else "does not hold")
    return "holds" if value > margin else "does not hold" if value < -margin else "inconclusive"


def _missing(key: str, fig: str, claim: str, spec: str, runs: dict[str, Any], need: list[str]) -> Verdict | None:
    lost = [n for n in need if not runs.get(n)]
    if lost:
        return Verdict(key, fig, claim, "not evaluated", "", None, "", None, spec,
                       f"missing runs: {', '.join(lost)}", {})
    return None


def _g(x: float, unit: str = "") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "never" if unit == "s" else "∞"
    return f"{x:.3g}" + (f" {unit}" if unit else "")


def _seeds(runs: dict[str, list[RunLog]], name: str) -> list[RunLog]:
    return [g for g in runs.get(name, []) if g.ticks]


# ------------------------------------------------------------------------------ faster / slower


def faster(key: str, fig: str, claim: str, spec: str, runs: dict[str, list[RunLog]], fast: str, slow: str,
           tasks: Sequence[str], frac: float = 0.01) -> Verdict:
    """``fast`` reaches ``frac`` of its initial error before ``slow``: value = t_slow − t_fast [s]."""
    if (m := _missing(key, fig, claim, spec, runs, [fast, slow])):
        return m
    a, b = _seeds(runs, slow), _seeds(runs, fast)
    ts, tf = [time_to(g, tasks, frac) for g in a], [time_to(g, tasks, frac) for g in b]
    d, margin = paired(ts, tf)
    finite = [x for x in ts + tf if math.isfinite(x)]
    margin = max(margin, 2 * a[0].meta.dt, REL_MARGIN * (max(finite) if finite else 0.0))
    out = decide(d, margin)
    t10 = [time_to(g, tasks, 0.1) for g in b], [time_to(g, tasks, 0.1) for g in a]
    ev = (f"time to {frac:.0%} of the initial error: {fast} {_g(float(np.mean(tf)), 's')}, {slow} "
          f"{_g(float(np.mean(ts)), 's')} (10 %: {_g(float(np.mean(t10[0])), 's')} vs {_g(float(np.mean(t10[1])), 's')})"
          f"; median σ_min {_g(sigma_median(b[0]))} vs {_g(sigma_median(a[0]))}; {len(a)} run(s) each")
    if all(math.isinf(x) for x in ts + tf):
        out, ev = "inconclusive", ev + "; neither reaches it"
    return Verdict(key, fig, claim, out, f"t_{frac:.0%}({slow}) − t_{frac:.0%}({fast}) [s]", d,
                   "> margin: holds; < −margin: does not hold", margin, spec, ev,
                   dict(t_fast=tf, t_slow=ts, diff=d, margin=margin))


def less_noticeable(key: str, fig: str, claim: str, spec: str, runs: dict[str, list[RunLog]], a: str, b: str,
                    tasks: Sequence[str]) -> Verdict:
    """The gap between two runs shrinks at steady state: value = |gap at t_10 %| − |gap at the end| (relative)."""
    if (m := _missing(key, fig, claim, spec, runs, [a, b])):
        return m
    A, B = _seeds(runs, a)[0], _seeds(runs, b)[0]
    ea, eb = normalized(A, tasks), normalized(B, tasks)
    k = min(ea.size, eb.size)
    t = time_to(A, tasks, 0.1)
    i = min(k - 1, int(t / A.meta.dt)) if math.isfinite(t) else k // 2
    rel = lambda x, y: abs(x - y) / max(x, y, 1e-300)  # noqa: E731
    mid, end = rel(ea[i], eb[i]), rel(steady(A, tasks), steady(B, tasks))
    d = mid - end
    ev = (f"relative gap {_g(mid)} at t = {i * A.meta.dt:.2f} s (when {a} reaches 10 %), {_g(end)} at steady state")
    return Verdict(key, fig, claim, decide(d, REL_MARGIN), "relative gap mid-run − at steady state [1]", d,
                   "> margin: holds", REL_MARGIN, spec, ev, dict(mid=mid, end=end))


def both_converge(key: str, fig: str, claim: str, spec: str, runs: dict[str, list[RunLog]], names: Sequence[str],
                  tasks: Sequence[str], expect: bool = True) -> Verdict:
    """Every seed of every named run converges (``expect``) — or none does (``expect=False``)."""
    if (m := _missing(key, fig, claim, spec, runs, list(names))):
        return m
    rows, decaying, ok = [], [], 0
    total = 0
    for n in names:
        for g in _seeds(runs, n):
            c = converged(g, tasks)
            total += 1
            ok += c == expect
            if not c and still_decaying(g)[0]:
                decaying.append(n)
            rows.append(f"{n}: {'converged' if c else 'not converged'} (steady {_g(steady(g, tasks))})")
    share = ok / total
    out = "holds" if share == 1.0 else "does not hold" if share == 0.0 else "inconclusive"
    if decaying and out != "holds":
        out = "inconclusive"
    ev = "; ".join(sorted(set(rows))[:6]) + (f"; still decaying at the end: {', '.join(sorted(set(decaying)))}"
                                             if decaying else "")
    return Verdict(key, fig, claim, out, f"share of runs {'converged' if expect else 'not converged'} [1]", share,
                   "1: holds; 0: does not hold; between, or still decaying: inconclusive", None, spec, ev,
                   dict(share=share, runs=total, still_decaying=decaying))


def lower(key: str, fig: str, claim: str, spec: str, runs: dict[str, list[RunLog]], small: str, big: str,
          stat, metric: str, unit: str = "") -> Verdict:
    """``stat(small) < stat(big)`` beyond the margin: value = stat(big) − stat(small)."""
    if (m := _missing(key, fig, claim, spec, runs, [small, big])):
        return m
    s, b = [stat(g) for g in _seeds(runs, small)], [stat(g) for g in _seeds(runs, big)]
    d, margin = paired(b, s)
    margin = max(margin, REL_MARGIN * max(abs(float(np.mean(b))), abs(float(np.mean(s)))))
    ev = (f"{metric}: {small} {_g(float(np.mean(s)), unit)}, {big} {_g(float(np.mean(b)), unit)} "
          f"({len(s)} run(s) each{', spread 2σ' if len(s) > 1 else ''})")
    return Verdict(key, fig, claim, decide(d, margin), f"{metric} of {big} − {small} {('[' + unit + ']') if unit else ''}",
                   d, "> margin: holds; < −margin: does not hold", margin, spec, ev,
                   dict(small=s, big=b, diff=d, margin=margin))


# ------------------------------------------------------------------------------ specific rows


def tsvd_discontinuous(key: str, spec: str, runs: dict[str, list[RunLog]], tsvd: str, ref: str,
                       threshold: float) -> Verdict:
    """Fig. 3: tsvd's command jumps where σ_min crosses its threshold; value = jump(tsvd)/jump(ref) − 1."""
    claim = "the truncated pseudo-inverse introduces discontinuities in every singular position (Fig. 3)"
    if (m := _missing(key, "Fig. 3", claim, spec, runs, [tsvd, ref])):
        return m
    T, R = _seeds(runs, tsvd)[0], _seeds(runs, ref)[0]
    sig = T.sigma_min
    crossings = int(np.count_nonzero(np.diff(np.sign(sig - threshold)) != 0))
    jt, jr = max_jump(T), max_jump(R)
    d = jt / max(jr, 1e-12) - 1.0
    ev = (f"σ_min crosses the truncation threshold {threshold:g} {crossings} times; largest per-tick command jump "
          f"{_g(jt, 'rad/s')} (tsvd) vs {_g(jr, 'rad/s')} ({ref}); median σ_min {_g(sigma_median(T))}")
    out = decide(d, 1.0) if crossings else "inconclusive"
    if not crossings:
        ev += ": the run meets no singular position, so the claim is not tested here"
    return Verdict(key, "Fig. 3", claim, out, f"max jump(tsvd) / max jump({ref}) − 1 [1]", d,
                   "> margin (a jump at least twice the reference's) with a σ_min crossing: holds", 1.0, spec, ev,
                   dict(crossings=crossings, tsvd_jump=jt, ref_jump=jr))


def worst(key: str, spec: str, runs: dict[str, list[RunLog]], candidate: str, others: Sequence[str],
          tasks: Sequence[str]) -> Verdict:
    """Fig. 3: ``candidate`` has the largest main-task ∫error: value = (iae(cand) − max others)/max others."""
    claim = "comparing the three inversions, the truncated Moore-Penrose yields the worst result (Fig. 3)"
    if (m := _missing(key, "Fig. 3", claim, spec, runs, [candidate, *others])):
        return m
    scores = {n: iae(_seeds(runs, n)[0], tasks) for n in (candidate, *others)}
    top = max(scores[n] for n in others)
    d = (scores[candidate] - top) / max(top, 1e-300)
    ev = "∫Σ‖e‖/tol dt of the main task: " + ", ".join(f"{n} {_g(v, 's')}" for n, v in scores.items())
    return Verdict(key, "Fig. 3", claim, decide(d, REL_MARGIN), f"(IAE({candidate}) − max IAE(others)) / max [1]", d,
                   "> margin: holds; < −margin: does not hold", REL_MARGIN, spec, ev, dict(iae=scores))


def pinv_unbounded(key: str, spec: str, runs: dict[str, list[RunLog]], pinv: str, robust: Sequence[str]) -> Verdict:
    """Ours: at a true singularity pinv's command exceeds the velocity limits while the robust inverses' do not."""
    claim = "at a true singularity the pseudo-inverse's command bursts past the velocity limits; tsvd, DLS, SRI stay within"
    if (m := _missing(key, "ours", claim, spec, runs, [pinv, *robust])):
        return m
    ratio = {n: float(np.max(np.abs(g.qdot) / g.meta.v_max)) for n in (pinv, *robust) for g in _seeds(runs, n)[:1]}
    v = ratio[pinv]
    ok = v > 1.0 and all(ratio[n] <= 1.0 for n in robust)
    return Verdict(key, "ours", claim, "holds" if ok else "does not hold", "max_jk |q̇_j| / v_max,j of pinv [1]", v,
                   "> 1 for pinv and ≤ 1 for the others: holds", None, spec,
                   "max |q̇|/v_max: " + ", ".join(f"{n} {_g(x)}" for n, x in ratio.items()), dict(ratio=ratio))


def no_singularity(key: str, spec: str, runs: dict[str, list[RunLog]], names: Sequence[str]) -> Verdict:
    claim = "no singular configuration was reached (Fig. 4b)"
    if (m := _missing(key, "Fig. 4", claim, spec, runs, list(names))):
        return m
    lows = [float(np.nanmin(g.sigma_min)) for n in names for g in _seeds(runs, n)]
    v = min(lows)
    return Verdict(key, "Fig. 4", claim, "holds" if v >= SINGULAR_SIGMA else "does not hold",
                   "smallest σ_min over all runs [unit of N]", v, f"≥ {SINGULAR_SIGMA:g} (= β): holds", None, spec,
                   f"min σ_min {_g(v)} over {len(lows)} runs of {', '.join(names)}", dict(sigma_min=lows))


def limits_reached(key: str, spec: str, runs: dict[str, list[RunLog]], name: str, count: int = 2) -> Verdict:
    claim = "without the null-space task two joints reach their limits (Fig. 6b)"
    if (m := _missing(key, "Fig. 6", claim, spec, runs, [name])):
        return m
    hit = [joints_at_limits(g) for g in _seeds(runs, name)]
    n = float(np.median([len(h) for h in hit]))
    ev = f"joints at a limit (within {LIMIT_NEAR:g} rad or at a stop): " + "; ".join(", ".join(h) or "none" for h in hit[:3])
    return Verdict(key, "Fig. 6", claim, "holds" if n >= count else "does not hold",
                   "joints at a limit, median over seeds [1]", n, f"≥ {count}: holds", None, spec, ev,
                   dict(joints=[list(h) for h in hit]))


def undisturbed(key: str, spec: str, runs: dict[str, list[RunLog]], with_: str, without: str,
                tasks: Sequence[str]) -> Verdict:
    """Fig. 5–6: before the run without avoidance meets a limit, the main error differs little."""
    claim = "the null-space task works without affecting the effector's position (Fig. 5–6)"
    if (m := _missing(key, "Fig. 5", claim, spec, runs, [with_, without])):
        return m
    a, b = _seeds(runs, with_)[0], _seeds(runs, without)[0]
    hit = np.flatnonzero(b.at_stop.any(axis=1))
    k = min(int(hit[0]) if hit.size else b.ticks, a.ticks, b.ticks)
    na, nb = normalized(a, tasks)[:k], normalized(b, tasks)[:k]
    change = float(np.max(np.abs(na - nb)) / max(nb[0], 1e-12)) if k else math.nan
    return Verdict(key, "Fig. 5", claim, decide(UNDISTURBED - change, 0.0) if k else "inconclusive",
                   "max |Δ main error| / initial, before the first stop [1]", change, f"≤ {UNDISTURBED:g}: holds",
                   None, spec, f"up to t = {k * a.meta.dt:.2f} s the main error differs by {change:.1%} of its initial value",
                   dict(change=change, window_s=k * a.meta.dt))


def _active_from(log: RunLog) -> int:
    """First tick where a QP bound of velocity_box is active (recomputed from the logged q)."""
    m = log.meta
    gamma = float(m.controller_config.get("limit_gain", 0.5))
    lb, ub = velocity_box(log.q, m.q_min, m.q_max, m.v_max, m.dt, gamma)
    act = (np.abs(log.qdot - lb) <= BOUND_TOL) | (np.abs(log.qdot - ub) <= BOUND_TOL)
    hit = np.flatnonzero(act.any(axis=1))
    return int(hit[0]) if hit.size else log.ticks


def qp_matches(key: str, spec: str, runs: dict[str, list[RunLog]], cf: str, qp: str) -> Verdict:
    """Ours: the QP solver (shortcut off: solved on every tick) reproduces the closed form while no bound is active."""
    claim = "QP-SRI, solved on every tick, equals closed-form SRI while no bound is active (ours)"
    if (m := _missing(key, "ours", claim, spec, runs, [cf, qp])):
        return m
    a, b = _seeds(runs, cf)[0], _seeds(runs, qp)[0]
    shortcut = b.meta.controller_config.get("shortcut", True)
    solved = int(np.count_nonzero(np.asarray(b.solve_us) > 0))
    k = min(_active_from(b), a.ticks, b.ticks)
    dq = float(np.max(np.abs(a.qdot[:k] - b.qdot[:k]))) if k else math.nan
    ev = (f"over the first {k * a.meta.dt:.2f} s (until a bound is active) max |Δq̇| = {_g(dq, 'rad/s')}; the "
          f"solver ran on {solved} of {b.ticks} ticks (shortcut {'on' if shortcut else 'off'})")
    out = decide(MATCH_QDOT - dq, 0.0) if k else "inconclusive"
    if shortcut or solved < k:
        out, ev = "inconclusive", ev + ": with the shortcut on, the closed form is compared with itself"
    return Verdict(key, "ours", claim, out, "max |q̇_QP − q̇_cf| before a bound is active [rad/s]", dq,
                   f"≤ {MATCH_QDOT:g}: holds", None, spec, ev, dict(window_s=k * a.meta.dt, max_dqdot=dq, solved=solved))


def qp_within_limits(key: str, spec: str, runs: dict[str, list[RunLog]], names: Sequence[str],
                     noise: float | None) -> Verdict:
    """Ours: QP runs never command past their limits nor leave them beyond noise."""
    claim = "the QP with hard limits never violates them (ours)"
    if (m := _missing(key, "ours", claim, spec, runs, list(names))):
        return m
    margin = 0.0 if noise is None else NOISE_SIGMAS * noise + SOFT_STOP
    bad, rows = 0, []
    for n in names:
        for g in _seeds(runs, n):
            mt = run_metrics(g)
            over = int(((g.q < g.meta.q_min - margin) | (g.q > g.meta.q_max + margin)).any(axis=1).sum())
            ticks = mt.position_violation_ticks + mt.velocity_violation_ticks + over
            bad += ticks
            rows.append(f"{n}: {mt.position_violation_ticks} / {mt.velocity_violation_ticks} ticks commanded past the "
                        f"position / velocity limits, {over} ticks measured beyond {margin:g} rad")
    return Verdict(key, "ours", claim, "holds" if bad == 0 else "does not hold", "ticks with a violation [ticks]",
                   float(bad), "0: holds", None, spec, "; ".join(rows[:4]), dict(violation_ticks=bad))
