"""Anomaly flags: a chattering run and a still-decaying run are flagged, a clean run is not."""

from __future__ import annotations

import numpy as np
from runlog_factory import make_log

from cdtsqp.run.anomalies import CHATTER_HZ, anomalies, chatter_rate, still_decaying
from cdtsqp.run.runlog import RunLog
from cdtsqp.run.summary import summarize


def _log(qdot=None, err=None, T=800):
    base = make_log(T=T)
    arrays = {k: getattr(base, k).copy() for k in RunLog._ARRAYS}
    arrays["qdot"] = 0.05 * np.ones_like(arrays["qdot"]) if qdot is None else qdot
    if err is not None:
        arrays["err"] = err
    return RunLog.from_arrays(base.meta, arrays, list(base.status_names), [])


def test_a_clean_run_has_no_flags():
    log = _log()
    assert anomalies(log) == () and summarize(log).anomalies == ()


def test_a_chattering_run_is_flagged():
    T = 800
    q = 0.05 * np.ones((T, 4))
    q[200:600, 1] = 0.3 * (-1.0) ** np.arange(400)  # 2 s of sign changes on every tick (200/s)
    log = _log(q)
    rate, joint, t0 = chatter_rate(log)
    assert joint == "j1" and rate > 150 and 0.9 <= t0 <= 1.1
    flags = anomalies(log)
    assert any(f.startswith("chattering") and "j1" in f for f in flags)
    assert summarize(log).anomalies == flags
    small = q.copy()
    small[200:600, 1] *= 1e-3  # below CHATTER_MIN_QDOT: noise around zero, not chattering
    assert not any(f.startswith("chattering") for f in anomalies(_log(small)))
    assert CHATTER_HZ < rate


def test_a_still_decaying_run_is_flagged_and_a_converged_one_not():
    T = 800
    t = np.arange(T)[:, None] * 0.005
    decaying = 0.5 * np.exp(-0.5 * t) * np.ones((1, 2))  # ‖e‖/tol ≫ 1 at the end, still falling
    dec, drop = still_decaying(_log(err=decaying))
    assert dec and drop > 0.10
    assert any(f.startswith("still decaying") for f in anomalies(_log(err=decaying)))
    converged = 1e-5 * np.exp(-0.5 * t) * np.ones((1, 2))  # falling, but within tolerance
    assert not still_decaying(_log(err=converged))[0]
    flat = 0.5 * np.ones((T, 2))  # stuck above tolerance: not decaying (a steady state)
    assert not still_decaying(_log(err=flat))[0]
    tol = np.array([1e-3, 2e-3])  # runlog_factory's tolerances
    each_within = 0.6 * tol * np.exp(-0.5 * (t - t[-1]))  # each task ends at 0.6 tol, still falling (the sum 1.2)
    assert not still_decaying(_log(err=each_within))[0]
    one_outside = each_within * np.array([1.0, 3.0])  # the second task ends at 1.8× its tolerance, falling
    assert still_decaying(_log(err=one_outside))[0]


def test_a_velocity_burst_is_flagged():
    q = 0.05 * np.ones((800, 4))
    q[300, 2] = 5.0  # v_max = 2 rad/s
    assert any(f.startswith("velocity burst") and "j2" in f for f in anomalies(_log(q)))
