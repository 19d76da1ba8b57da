"""RunLog buffers and the run summary (convergence, stops, violations, verdict, table)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console
from runlog_factory import make_log, make_meta

from cdtsqp.run.runlog import RunLog, RunMeta
from cdtsqp.run.summary import summarize, summary_table


def _row(log: RunLog, t: float, q, err, *, qdot=None, status="ok", fallback=False, at_stop=None,
         sigma=0.1, damping=0.01, tick_us=50.0):
    n = len(log.meta.joint_names)
    x = np.array([1.0, 0, 0, 0, 0, 0, 0, 0])
    log.append(t, np.asarray(q, float), np.zeros(n) if qdot is None else np.asarray(qdot, float),
               np.atleast_1d(np.asarray(err, float)), sigma, damping, 0.5, tick_us, 10.0, status,
               fallback, np.zeros(n, bool) if at_stop is None else np.asarray(at_stop, bool),
               x, x, x, x)


def test_append_slices_and_grows_past_capacity():
    log = make_log(T=300, capacity=7)  # doubles 7 -> 14 -> ... -> 448
    ref = make_log(T=300)
    assert log.ticks == 300
    for name in RunLog._ARRAYS:
        a, b = getattr(log, name), getattr(ref, name)
        assert a.shape == b.shape and len(a) == 300, name
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert log.status_names == ["ok", "max_iter"]
    assert log.status[200] == 1 and log.status[199] == 0 and log.fallback.sum() == 1


def test_append_rejects_wrong_shapes_and_event_levels():
    log = RunLog(make_meta(n=3, k=1), 4)
    with pytest.raises(ValueError):
        _row(log, 0.0, np.zeros(4), 0.1)  # 4 joints for a 3-joint log
    with pytest.raises(ValueError):
        log.event(0, "fatal", "no such level")


def test_meta_validates_and_round_trips_through_json():
    config = {"gain": np.float64(2.0), "model": Path("m.xml"), "w": np.array([1, 2]), "k": (1,)}
    meta = make_meta(v_max=np.array([np.inf, 1.0, 2.0, 3.0]), controller_config=config)
    back = RunMeta.from_dict(json.loads(json.dumps(meta.to_dict())))
    assert back.to_dict() == meta.to_dict()
    assert meta.controller_config == {"gain": 2.0, "model": "m.xml", "w": [1, 2], "k": [1]}
    assert np.isinf(back.v_max[0])
    with pytest.raises(ValueError, match="tolerance"):
        make_meta(tolerances={})
    with pytest.raises(ValueError, match="q_min"):
        make_meta(q_min=np.zeros(3))


def test_convergence_time_is_after_the_last_excursion():
    log = RunLog(make_meta(n=1, k=1, dt=0.1, tolerances={"absolute pose": 0.01}), 10)
    errs = [1.0, 0.1, 0.005, 0.002, 0.02, 0.009, 0.008, 0.001, 0.0005, 0.0001]
    for i, e in enumerate(errs):  # dips below tol at tick 2, rises at 4, stays below from 5
        _row(log, 1.0 + i * 0.1, [0.0], e)
    s = summarize(log).tasks[0]
    assert s.converged and s.converge_time == pytest.approx(0.5)
    assert s.final_error == 0.0001
    assert summarize(log).verdict == "converged in 0.5 s"


def test_not_converged_names_the_worst_task():
    meta = make_meta(n=1, k=2, tolerances={"absolute pose": 0.01, "rel/translation": 0.001})
    log = RunLog(meta, 3)
    for i, e in enumerate([[0.5, 0.5], [0.005, 0.2], [0.001, 0.03]]):
        _row(log, i * 0.005, [0.0], e)
    s = summarize(log)
    assert [x.converged for x in s.tasks] == [True, False]
    assert s.tasks[1].converge_time is None and not s.converged
    assert s.verdict == "did not converge: task rel/translation error 0.03 > tol 0.001"


def test_nan_error_never_converges_and_error_event_is_in_the_verdict():
    log = RunLog(make_meta(n=1, k=1), 2)
    _row(log, 0.0, [0.0], 0.0)
    _row(log, 0.005, [0.0], np.nan)
    log.event(1, "error", "non-finite q̇: run stopped")
    s = summarize(log)
    assert not s.tasks[0].converged and s.tasks[0].final_error is None
    assert "non-finite" in s.verdict and "stopped at tick 1" in s.verdict and s.errors == 1
    json.dumps(s.to_dict(), allow_nan=False)  # no NaN leaks into JSON


def test_stop_transitions_and_limit_violations_per_joint():
    meta = make_meta(n=2, k=1, q_min=np.array([-1.0, -1.0]), q_max=np.array([1.0, 1.0]),
                     v_max=np.array([2.0, 2.0]))
    log = RunLog(meta, 8)
    stops = [[1, 0], [1, 0], [0, 0], [1, 1], [1, 1], [0, 0], [0, 1], [0, 0]]
    qs = [[1.0, 0], [1.0 + 1e-10, 0], [1.0 + 1e-6, 0], [0, -1.01], [0, -1.0], [0, 0], [0, 0], [0, 0]]
    qdots = [[0, 0], [2.0 + 1e-10, 0], [0, -2.5], [0, 0], [0, 3.0], [0, 0], [0, 0], [0, 0]]
    for i in range(8):
        _row(log, i * 0.005, qs[i], 0.0, qdot=qdots[i], at_stop=stops[i])
    s = summarize(log)
    # at_stop[0] at tick 0 is not a transition; j0: ticks 2->3; j1: 2->3 and 5->6
    assert s.stop_events == {"j0": 1, "j1": 2} and s.stop_events_total == 3
    # a violation is a command q + q̇ dt that goes (further) past the range: j0 at tick 1; j0 resting
    # 1e-6 past it (q̇ = 0) and j1 moving back in from −1.01 are not; the 0.01 outside is penetration
    assert s.position_violations == {"j0": 1, "j1": 0}
    assert s.max_penetration == pytest.approx(0.01)
    assert s.velocity_violations == {"j0": 0, "j1": 2}
    assert s.qdot_max == 3.0 and s.qdot_max_joint == "j1"


def test_counts_timing_and_nan_controller_quantities():
    log = make_log(T=400)
    s = summarize(log)
    assert s.ticks == 400 and s.sim_time == pytest.approx(400 * 0.005)
    assert s.solver_failures == 1 and s.fallbacks == 1
    assert s.status_counts == {"ok": 399, "max_iter": 1}
    assert s.tick_us_median == float(np.median(log.tick_us))
    assert s.tick_us_p99 == float(np.percentile(log.tick_us, 99))
    assert s.sigma_min_min == float(log.sigma_min.min())
    assert s.damping_mean == float(np.mean(log.damping))
    assert s.position_violations["j0"] == 50 and s.stop_events["j0"] == 1
    assert s.warnings == 1 and s.errors == 0


def test_empty_log_and_summary_table_side_by_side():
    empty = summarize(RunLog(make_meta(), 10))
    assert empty.ticks == 0 and empty.verdict == "no ticks recorded"
    assert empty.tasks[0].final_error is None and empty.qdot_max is None
    full = summarize(make_log(T=50))
    table = summary_table([full, empty], ["A.rrd", "B.rrd"])
    assert [str(c.header) for c in table.columns] == ["metric", "A.rrd", "B.rrd"]
    console = Console(width=200, record=True)
    console.print(table)
    text = console.export_text()
    assert "absolute pose: final ‖e‖ / tol" in text and "no ticks recorded" in text
    assert "simulated time [s]" in text and "max |q̇| [rad/s]" in text  # not eaten as markup


def test_violations_count_ticks_and_joint_ticks_apart():
    """A tick where two joints are past their velocity limit is one tick and two joint-ticks."""
    from runlog_factory import make_log

    from cdtsqp.run.summary import summarize

    log = make_log()
    arrays = {k: getattr(log, k).copy() for k in RunLog._ARRAYS}
    arrays["qdot"][:] = 0.0
    arrays["qdot"][10:15, :2] = 1e3  # 5 ticks, 2 joints each
    s = summarize(RunLog.from_arrays(log.meta, arrays, list(log.status_names), []))
    assert s.velocity_violation_ticks == 5 and s.velocity_violations_total == 10
