"""The paper's claims (§IV) and ours, each a small function that computes a verdict from run logs.

A claim returns a :class:`Verdict`: "holds", "partly holds", "does not hold" or "not evaluated",
the measured numbers it rests on (a sentence and a dict), and, when it does not hold, the likely
reason, also derived from the numbers. The thresholds that turn numbers into verdicts are
module constants, stated in the report.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from cdtsqp.analysis.metrics import run_metrics, steady_state
from cdtsqp.limits.velocity_box import velocity_box
from cdtsqp.run.runlog import RunLog

SIMILAR_RATIO = 2.0  # steady states are "similar" if both within tolerance or within this ratio  [1]
JUMP_FACTOR = 10.0  # a jump is a discontinuity if ≥ this × the SRI's largest per-tick jump  [1]
SINGULAR_SIGMA = 1e-4  # σ_min below this (= β) counts as a singular configuration  [unit of N]
UNDISTURBED = 0.05  # main-task error change allowed by a null-space task, share of ‖e(0)‖  [1]
MATCH_QDOT = 1e-6  # QP and closed form "match" if |Δq̇| stays below this  [rad/s]
BOUND_TOL = 1e-9  # a QP bound is active where q̇ is this close to it  [rad/s]
NOISE_SIGMAS = 3.0  # measured q may exceed a limit by this many noise σ ...
SOFT_STOP = 3e-3  # ... plus MuJoCo's soft-stop penetration before it counts as a violation  [rad]
AS_WELL = 1.05  # the QP converges "at least as well" if its steady error ≤ this × the closed form's


class Verdict(NamedTuple):
    key: str
    claim: str
    verdict: str  # holds | partly holds | does not hold | not evaluated
    evidence: str  # the measured numbers, one sentence
    reason: str  # likely reason when it does not (fully) hold, else ""
    numbers: dict[str, Any]


def _verdict(parts: list[bool]) -> str:
    return "holds" if all(parts) else "partly holds" if any(parts) else "does not hold"


def _main(log: RunLog) -> list[int]:
    """Columns of the tasks with a finite tolerance (the main tasks)."""
    return [j for j, t in enumerate(log.meta.task_names) if math.isfinite(log.meta.tolerances[t])]


def normalized_error(log: RunLog) -> np.ndarray:
    """Σ over the main tasks of ‖e_k‖ / tol_k at each tick  [1] (1 = one tolerance)."""
    cols = _main(log)
    tol = np.array([log.meta.tolerances[log.meta.task_names[j]] for j in cols])
    return (log.err[:, cols] / tol).sum(axis=1) if cols else np.zeros(log.ticks)


def steady_normalized(log: RunLog) -> float:
    """Steady-state value of the normalized main-task error  [1]."""
    v = steady_state(normalized_error(log))
    return math.inf if v is None else v


def iae(log: RunLog) -> float:
    """∫ normalized main-task error dt  [s]."""
    return float(normalized_error(log).sum() * log.meta.dt)


def max_jump(log: RunLog) -> tuple[float, int]:
    """Largest per-tick change of the command max_j |q̇_j(k+1) − q̇_j(k)| [rad/s] and its tick."""
    if log.ticks < 2:
        return 0.0, 0
    d = np.abs(np.diff(log.qdot, axis=0)).max(axis=1)
    k = int(np.argmax(d))
    return float(d[k]), k + 1


def conv_time(log: RunLog) -> float:
    t = run_metrics(log).converge_time
    return math.inf if t is None else t


def _s(x: float | None, unit: str = "", digits: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, float) and not math.isfinite(x):
        return "never" if unit == "s" else "∞"
    return f"{x:.{digits}g}" + (f" {unit}" if unit else "")


def _missing(key: str, claim: str, runs: dict[str, RunLog], need: list[str]) -> Verdict | None:
    lost = [n for n in need if n not in runs or runs[n].ticks == 0]
    if lost:
        return Verdict(key, claim, "not evaluated", f"missing runs: {', '.join(lost)}", "", {})
    return None


# ------------------------------------------------------------------------------ the paper


def sri_faster_than_dls(runs: dict[str, RunLog], dls: str = "cf-dls", sri: str = "cf-sri") -> Verdict:
    """Claim 1 (Fig. 2): SRI converges faster than DLS; the steady states are similar."""
    claim = "SRI converges faster than DLS; steady states similar (Fig. 2)"
    if (m := _missing("1", claim, runs, [dls, sri])):
        return m
    td, ts = conv_time(runs[dls]), conv_time(runs[sri])
    ed, es = steady_normalized(runs[dls]), steady_normalized(runs[sri])
    faster = ts < td
    similar = (ed <= 1 and es <= 1) or (max(ed, es) <= SIMILAR_RATIO * min(ed, es))
    sig = runs[sri].sigma_min
    damped = float(np.mean(runs[sri].damping > 0)) if runs[sri].ticks else 0.0
    ev = (f"converged at {_s(ts, 's')} (SRI) vs {_s(td, 's')} (DLS); steady-state Σ‖e‖/tol "
          f"{_s(es)} (SRI) vs {_s(ed)} (DLS); SRI damped σ_min on {damped:.0%} of its ticks "
          f"(median σ_min {_s(float(np.median(sig)))})")
    reason = ""
    if not faster:
        cd, cs = runs[dls].meta.controller_config, runs[sri].meta.controller_config
        lam = _s(cd.get("lambda_", cd.get("lambda")))
        lmax, mu = _s(cs.get("lambda_max")), _s(cs.get("mu"))
        dls_sig = float(np.median(runs[dls].sigma_min))
        reason = (f"with λ_DLS = {lam} below the singular values met (median σ_min {_s(dls_sig)} under DLS) "
                  f"DLS is almost the pseudo-inverse, while SRI damps the σ_min direction with up to "
                  f"λ_Max = {lmax} whenever σ_min < μ = {mu}, which is {damped:.0%} of this run: SRI can "
                  "only be the faster one where σ_min ≈ λ_DLS")
        if ts == td:
            reason = "both converge at the same tick: " + reason
    elif not similar:
        reason = "the steady states differ by more than a factor 2: the slower law ends near a singular configuration"
    return Verdict("1", claim, _verdict([faster, similar]), ev, reason,
                   dict(t_sri=ts, t_dls=td, ss_sri=es, ss_dls=ed, sri_damped_share=damped))


def tsvd_worst(runs: dict[str, RunLog], tsvd: str = "cf-tsvd", others: tuple[str, ...] = ("cf-dls", "cf-sri"),
               threshold: float = 1e-2) -> Verdict:
    """Claim 2 (Fig. 3): the truncated pseudo-inverse is the worst and discontinuous at singularities."""
    claim = "Truncated pseudo-inverse is worst and discontinuous at singular configurations (Fig. 3)"
    if (m := _missing("2", claim, runs, [tsvd, *others])):
        return m
    scores = {n: iae(runs[n]) for n in (tsvd, *others, "cf-pinv") if n in runs}
    worst = max((n for n in (tsvd, *others)), key=lambda n: scores[n])
    jt, kt = max_jump(runs[tsvd])
    ref = max(max_jump(runs[n])[0] for n in others if "sri" in n) if any("sri" in n for n in others) else 0.0
    sig = runs[tsvd].sigma_min
    crossings = np.flatnonzero(np.diff(np.sign(sig - threshold)) != 0) + 1
    near = crossings.size > 0 and int(np.min(np.abs(crossings - kt))) <= 2
    discontinuous = crossings.size > 0 and jt >= JUMP_FACTOR * max(ref, 1e-12)
    ev = ("∫Σ‖e‖/tol dt of the main task: " + ", ".join(f"{n} {_s(v)} s" for n, v in scores.items())
          + f"; largest command jump {_s(jt, 'rad/s')} for tsvd (tick {kt}, {'at' if near else 'not at'} a "
          f"σ_min crossing of {threshold:g}; {crossings.size} crossings) vs {_s(ref, 'rad/s')} for SRI")
    reasons = []
    if worst != tsvd:
        qd = {n: run_metrics(runs[n]).qdot_max for n in (tsvd, worst)}
        reasons.append(f"{worst}, not tsvd, has the largest main-task error integral: it commands up to "
                       f"{_s(qd[worst], 'rad/s')} near the singular configuration and drifts off the task, "
                       f"while tsvd ({_s(qd[tsvd], 'rad/s')} at most) only gives up the σ_min direction "
                       "and stays at the truncation threshold")
    if not discontinuous:
        reasons.append("σ_min never crossed the truncation threshold" if crossings.size == 0 else
                       "the truncated direction carried little error, so dropping it hardly changed q̇")
    return Verdict("2", claim, _verdict([worst == tsvd, discontinuous]), ev, "; ".join(reasons),
                   dict(iae=scores, worst=worst, tsvd_jump=jt, sri_jump=ref, crossings=int(crossings.size)))


def sri_physical(runs: dict[str, RunLog], dls: str = "cf-dls", sri: str = "cf-sri") -> Verdict:
    """Claim 3 (Fig. 4): SRI keeps σ_min higher than DLS, has a smaller steady error, no singularity."""
    claim = ("On the physical setup SRI keeps σ_min higher than DLS and has a smaller steady-state "
             "error; no singular configuration is reached (Fig. 4)")
    if (m := _missing("3", claim, runs, [dls, sri])):
        return m
    md, ms = run_metrics(runs[dls]), run_metrics(runs[sri])
    higher = (ms.sigma_min_min or 0) > (md.sigma_min_min or 0)
    ed, es = steady_normalized(runs[dls]), steady_normalized(runs[sri])
    smaller = es < ed
    regular = (ms.sigma_min_min or 0) >= SINGULAR_SIGMA
    ev = (f"min σ_min {_s(ms.sigma_min_min)} (SRI) vs {_s(md.sigma_min_min)} (DLS), median "
          f"{_s(ms.sigma_min_median)} vs {_s(md.sigma_min_median)}; steady Σ‖e‖/tol {_s(es)} (SRI) vs "
          f"{_s(ed)} (DLS); max |q̇| {_s(ms.qdot_max, 'rad/s')} (SRI) vs {_s(md.qdot_max, 'rad/s')} (DLS)")
    reason = ""
    if not (higher and smaller and regular):
        big = max(ms.qdot_max or 0, md.qdot_max or 0)
        reason = ("the null-space joint-limit step of law (8), z = (N_s P)⁺ r, is ill-conditioned: on this "
                  "mirrored task the one free direction is antisymmetric and the joint-limit gradient "
                  "symmetric, so N_s P → 0 near every mirrored configuration; cdtsqp damps (N_s P)⁺ with "
                  "the law's own inversion, which bounds its gain by 1/(2λ) (500 for λ_DLS = 1e-3, 50 for "
                  f"λ_Max = 1e-2), and the measurement noise still turns it into bursts of up to {_s(big, 'rad/s')}"
                  if big > 10 else "the two damped laws end in similar configurations")
    return Verdict("3", claim, _verdict([higher, smaller, regular]), ev, reason,
                   dict(sigma_min_sri=ms.sigma_min_min, sigma_min_dls=md.sigma_min_min, ss_sri=es, ss_dls=ed))


def _margin(log: RunLog) -> float:
    m = log.meta
    return float(np.min(np.minimum(log.q - m.q_min, m.q_max - log.q))) if log.ticks else math.nan


def jla_helps(runs: dict[str, RunLog], with_: str = "cf-sri", without: str = "cf-sri-nojla") -> Verdict:
    """Claim 4 (Fig. 5–6): null-space joint-limit avoidance lowers the steady error, keeps joints off
    their limits, and does not disturb the main task."""
    claim = ("Joint-limit avoidance in the null space reduces the steady-state error and keeps the "
             "joints off their limits, without disturbing the main task (Fig. 5–6)")
    if (m := _missing("4", claim, runs, [with_, without])):
        return m
    a, b = runs[with_], runs[without]
    ma, mb = run_metrics(a), run_metrics(b)
    ea, eb = steady_normalized(a), steady_normalized(b)
    first = np.flatnonzero(b.at_stop.any(axis=1))
    k = int(first[0]) if first.size else min(a.ticks, b.ticks)
    k = min(k, a.ticks, b.ticks)
    na, nb = normalized_error(a)[:k], normalized_error(b)[:k]
    change = float(np.max(np.abs(na - nb)) / max(nb[0], 1e-12)) if k else math.nan
    lower, off, calm = ea < eb, ma.stop_events == 0 and _margin(a) > _margin(b), change <= UNDISTURBED
    ev = (f"steady Σ‖e‖/tol {_s(ea)} with vs {_s(eb)} without; stop events {ma.stop_events} with "
          f"({', '.join(ma.joints_at_stops) or 'none'}) vs {mb.stop_events} without "
          f"({', '.join(mb.joints_at_stops) or 'none'}); closest approach to a limit {_s(_margin(a), 'rad')} "
          f"vs {_s(_margin(b), 'rad')}; before the first stop (t = {k * a.meta.dt:.2f} s) the main-task "
          f"error differs by up to {change:.1%} of its initial value; max |q̇| {_s(ma.qdot_max, 'rad/s')} with")
    reason = ""
    if not (lower and off and calm):
        reason = ("the avoidance step z = (N_s P)⁺ r of law (8) is near-singular where the free direction is "
                  "orthogonal to the joint-limit gradient (every mirrored configuration of this task): "
                  "noise-free it does nothing there; with noise its damped inverse still bursts"
                  if (ma.qdot_max or 0) > 10 or change > UNDISTURBED else
                  "the free DOF cannot move the joints that reach their stops far enough")
    return Verdict("4", claim, _verdict([lower, off, calm]), ev, reason,
                   dict(ss_with=ea, ss_without=eb, stops_with=ma.stop_events, stops_without=mb.stop_events,
                        disturbance=change))


# ------------------------------------------------------------------------------ ours


def _active_from(log: RunLog) -> int:
    """First tick where a QP bound of velocity_box is active (recomputed from the logged q)."""
    m = log.meta
    gamma = float(m.controller_config.get("limit_gain", 0.5))
    lb, ub = velocity_box(log.q, m.q_min, m.q_max, m.v_max, m.dt, gamma)
    act = (np.abs(log.qdot - lb) <= BOUND_TOL) | (np.abs(log.qdot - ub) <= BOUND_TOL)
    hit = np.flatnonzero(act.any(axis=1))
    return int(hit[0]) if hit.size else log.ticks


def qp_matches_sri(pairs: list[tuple[str, RunLog, RunLog]]) -> Verdict:
    """Ours (a): QP-SRI computes the closed-form SRI command while no limit is active.

    ``pairs``: (experiment, closed-form SRI run, QP-SRI run) on the same main-task-only scenario.
    """
    claim = "QP-SRI matches closed-form SRI while no limit is active (ours)"
    if not pairs:
        return Verdict("5", claim, "not evaluated", "no experiment ran both cf-sri and qp-sri on a main task alone", "", {})
    parts, texts, nums = [], [], {}
    for label, cf, qp in pairs:
        stops = [np.flatnonzero(g.at_stop.any(axis=1)) for g in (cf, qp)]
        k = min([_active_from(qp), cf.ticks, qp.ticks] + [int(s[0]) for s in stops if s.size])
        dq = float(np.max(np.abs(cf.qdot[:k] - qp.qdot[:k]))) if k else math.nan
        de = float(np.max(np.abs(cf.err[:k] - qp.err[:k]))) if k else math.nan
        ok = k > 0 and dq <= MATCH_QDOT
        parts.append(ok)
        nums[label] = dict(window_s=k * cf.meta.dt, max_dqdot=dq, max_derr=de)
        texts.append(f"{label}: over the first {k * cf.meta.dt:.2f} s (until a bound is active or a joint stops) "
                     f"max |Δq̇| = {_s(dq, 'rad/s')}, max |Δ‖e‖| = {_s(de)}")
    reason = "" if all(parts) else ("the QP solver's tolerance or a regularisation term separates the two "
                                    "beyond 1e-6 rad/s, and the closed loop amplifies it near a singularity")
    return Verdict("5", claim, _verdict(parts), "; ".join(texts), reason, nums)


def qp_within_limits(groups: dict[str, dict[str, RunLog]], noise: dict[str, float]) -> Verdict:
    """Ours (b): the QP never violates its hard limits, and converges at least as well where the
    closed form hits its stops. ``groups``: experiment → {controller: log}; ``noise``: σ [rad]."""
    claim = ("QP with hard limits never violates them and converges at least as well where the "
             "closed form hits its stops (ours)")
    clean, texts, better, nums = [], [], [], {}
    for label, runs in groups.items():
        sigma = noise.get(label)  # None: kinematic (rigid stops, exact q)
        margin = 0.0 if sigma is None else NOISE_SIGMAS * sigma + SOFT_STOP
        for name, log in runs.items():
            if log.meta.controller_config.get("type") != "qp" or not log.ticks:
                continue
            m = log.meta
            over = int(((log.q < m.q_min - margin) | (log.q > m.q_max + margin)).sum())
            met = run_metrics(log)
            ok = (met.stop_events == 0 and met.velocity_violations == 0 and met.position_violations == 0
                  and over == 0)
            clean.append(ok)
            nums[f"{label}/{name}"] = dict(stops=met.stop_events, velocity=met.velocity_violations,
                                           position_commands=met.position_violations,
                                           position_beyond_margin=over, max_penetration=met.max_penetration)
            if not ok:
                texts.append(f"{label}/{name}: {met.stop_events} stops, {met.velocity_violations} velocity "
                             f"violations, {met.position_violations} commands past a limit, {over} measured "
                             "positions past a limit beyond noise")
            twin = runs.get(name.replace("qp-", "cf-", 1))
            if twin is not None and run_metrics(twin).stop_events > 0:
                eq, ec = steady_normalized(log), steady_normalized(twin)
                better.append(eq <= AS_WELL * ec)
                texts.append(f"{label}: {twin.meta.controller} hits {run_metrics(twin).stop_events} stops, steady "
                             f"Σ‖e‖/tol {_s(ec)}; {name} {_s(eq)}")
    if not clean:
        return Verdict("6", claim, "not evaluated", "no QP run", "", {})
    n_runs = len(clean)
    head = (f"{sum(clean)} of {n_runs} QP runs without a stop event, a velocity violation, a command past a "
            f"position limit, or a measured position past one beyond noise (3σ + 3 mrad soft stop in MuJoCo, "
            f"0 in kinematic runs)")
    parts = [all(clean)] + ([all(better)] if better else [])
    reason = ""
    if not all(clean):
        reason = "a QP run left its box: its fallback command or a solver tolerance let a joint through"
    elif better and not all(better):
        reason = ("the QP stops short of the limit (γ-scaled position bounds) but the target still needs the "
                  "blocked joints, so part of the error remains")
    if not better:
        head += "; no closed-form run hit a stop, so the second half was not tested"
    return Verdict("6", claim, _verdict(parts), "; ".join([head] + texts), reason, nums)
