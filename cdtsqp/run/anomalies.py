"""Anomaly flags of one run: things a reviewer should see before trusting its numbers.

A pure function of a :class:`~cdtsqp.run.runlog.RunLog` (so of its recording too). Each flag is a
short sentence with the measured number and the threshold it crossed:

- **chattering**: sign changes of a joint's q̇ (both samples above ``CHATTER_MIN_QDOT``) in the
  worst one-second window, above ``CHATTER_HZ`` per second;
- **velocity burst**: a command |q̇_j| above the joint's velocity limit (the closed-form laws do
  not enforce it);
- **still decaying**: the run ends above tolerance while the main-task error still falls by more
  than ``DECAY_DROP`` over its last ``STEADY_SHARE`` (a "steady state" there is not one);
- verdicts within the noise margin are flagged by the claims (cdtsqp/analysis/claims.py).
"""

from __future__ import annotations

import math

import numpy as np

from cdtsqp.run.runlog import RunLog

CHATTER_HZ = 10.0  # sign changes of one joint's q̇ per second that count as chattering  [1/s]
CHATTER_MIN_QDOT = 1e-2  # |q̇| both sides of a sign change must exceed this  [rad/s]
DECAY_DROP = 0.10  # a run "still decays" if its error falls by more than this share over ...  [1]
STEADY_SHARE = 0.10  # ... the last share of the run  [1]


def main_normalized(log: RunLog) -> np.ndarray:
    """The worst task's ‖e_k‖ / tol_k at each tick, over tasks with a finite tolerance  [1].

    Above 1 means some task is outside its tolerance (a sum would flag a run whose tasks are
    each within tolerance, e.g. two at 0.6)."""
    m = log.meta
    cols = [j for j, t in enumerate(m.task_names) if math.isfinite(m.tolerances[t])]
    if not cols:
        return np.zeros(log.ticks)
    tol = np.array([m.tolerances[m.task_names[j]] for j in cols])
    return (log.err[:, cols] / tol).max(axis=1)


def chatter_rate(log: RunLog) -> tuple[float, str | None, float]:
    """Worst one-second count of q̇ sign changes: (rate [1/s], joint, start of the window [s])."""
    qd = log.qdot
    T = qd.shape[0]
    if T < 3:
        return 0.0, None, 0.0
    big = np.abs(qd) > CHATTER_MIN_QDOT
    flips = (np.sign(qd[1:]) != np.sign(qd[:-1])) & big[1:] & big[:-1]  # (T-1, n)
    w = max(1, int(round(1.0 / log.meta.dt)))
    c = np.cumsum(np.vstack([np.zeros((1, qd.shape[1])), flips]), axis=0)
    win = c[min(w, T - 1):] - c[:max(1, T - min(w, T - 1))]  # flips in each window of w ticks
    k, j = np.unravel_index(int(np.argmax(win)), win.shape)
    seconds = min(w, T - 1) * log.meta.dt
    return float(win[k, j]) / seconds, log.meta.joint_names[j], float(k * log.meta.dt)


def still_decaying(log: RunLog) -> tuple[bool, float]:
    """(the run ends above tolerance while its error still falls, the fall over the last window [1])."""
    e = main_normalized(log)
    if e.size < 10:
        return False, 0.0
    k = max(2, int(math.ceil(STEADY_SHARE * e.size)))
    a, b = float(np.median(e[-k:-k + max(1, k // 10)])), float(np.median(e[-max(1, k // 10):]))
    drop = (a - b) / a if a > 0 and math.isfinite(a) and math.isfinite(b) else 0.0
    return bool(b > 1.0 and drop > DECAY_DROP), drop


def anomalies(log: RunLog) -> tuple[str, ...]:
    """The run's anomaly flags (see the module docstring); empty when none."""
    out = []
    if not log.ticks:
        return ()
    rate, joint, t0 = chatter_rate(log)
    if rate > CHATTER_HZ:
        out.append(f"chattering: q̇ of {joint} changes sign {rate:.3g} times per second from t = {t0:.2f} s "
                   f"(threshold {CHATTER_HZ:g}/s)")
    over = np.abs(log.qdot) / log.meta.v_max
    if np.isfinite(over).all() and over.size and float(over.max()) > 1.0:
        k, j = np.unravel_index(int(np.argmax(over)), over.shape)
        out.append(f"velocity burst: |q̇| of {log.meta.joint_names[j]} {abs(log.qdot[k, j]):.3g} rad/s at "
                   f"t = {k * log.meta.dt:.2f} s ({over[k, j]:.3g}× its limit)")
    dec, drop = still_decaying(log)
    if dec:
        out.append(f"still decaying: the error fell by {drop:.0%} over the last {STEADY_SHARE:.0%} of the run and "
                   "ends above tolerance; a longer run may converge")
    return tuple(out)
