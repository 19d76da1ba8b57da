"""Constraints through a whole run: per-constraint min margin, ticks active and violated in the
summary (and its JSON), the closed form's violations said in a sentence, the margins recorded as
a time series and read back exactly, closest points drawn; `compare` puts QP and closed form side
by side on them."""

from __future__ import annotations

import dataclasses

import numpy as np

from cdtsqp.data import TASKS_DIR
from cdtsqp.recording.closest import CONSTRAINTS, PLOT_CONSTRAINTS
from cdtsqp.recording.reader import read_recording, recording_info
from cdtsqp.recording.recorder import write_recording
from cdtsqp.run.runner import run
from cdtsqp.run.summary import summarize, summary_table
from cdtsqp.scenario.scenario import load_scenario


def short(name: str, seconds: float):
    s = load_scenario(TASKS_DIR / f"{name}.yaml")
    s.spec.duration = seconds
    return dataclasses.replace(s, ticks=int(round(seconds / s.dt)))


def test_summary_counts_what_the_closed_form_does_not_prevent(tmp_path):
    s = short("panda_box_squeeze", 1.5)
    qp, cf = run(s, "qp-dls"), run(s, "cf-dls")
    (cq,), (cc,) = qp.summary.constraints, cf.summary.constraints
    assert cq.name == cc.name == "box_width" and cq.unit == "m"
    assert cq.enforced and not cc.enforced
    assert cq.ticks_violated == 0 and cq.min_margin > -1e-4 and cq.ticks_active > 0
    assert cc.ticks_violated > 50 and cc.min_margin < -0.02
    assert any("ignores constraints" in w and "box_width" in w for w in cf.summary.warnings_text)
    assert not any("constraint" in w for w in qp.summary.warnings_text)
    d = cf.summary.to_dict()
    assert d["constraints"][0]["ticks_violated"] == cc.ticks_violated
    # the margins are the log's: recomputed independently from the recorded Θ they agree
    k = s.constraints[0]
    step = s.control_step("cf-dls")
    i = cc.min_margin_tick
    step(cf.log.q[i])
    assert abs(k.min_margin() - cc.min_margin) < 1e-12
    table = summary_table([qp.summary, cf.summary], ["qp", "cf"])
    labels = [str(c) for c in table.columns[0]._cells]
    assert "box_width: min margin" in labels and "box_width: ticks active / violated" in labels


def test_margins_are_recorded_and_read_back_and_closest_points_drawn(tmp_path):
    s = short("panda_swap", 0.6)
    res = run(s, "cf-dls")
    path = write_recording(res.log, tmp_path / "swap.rrd", model_path=s.robot.model_path)
    back = read_recording(path)
    assert np.array_equal(back.margin, res.log.margin) and back.meta.constraints == res.log.meta.constraints
    assert summarize(back).constraints == res.summary.constraints
    entities = recording_info(path).entities
    assert PLOT_CONSTRAINTS in entities and f"{CONSTRAINTS}/arms_apart" in entities


def test_compare_puts_qp_and_closed_form_side_by_side_on_the_constraints(tmp_path):
    import yaml

    from cdtsqp.analysis.compare import compare

    data = yaml.safe_load((TASKS_DIR / "panda_box_squeeze.yaml").read_text())
    data["duration"] = 1.0
    spec = tmp_path / "squeeze.yaml"
    spec.write_text(yaml.safe_dump(data, sort_keys=False))
    cmp = compare(spec, out=tmp_path / "out")
    report = (tmp_path / "out" / "report.md").read_text()
    assert "box_width: min margin [m] / violated [ticks]" in report and "no (closed form)" in report
    rows = {r.controller: r for r in cmp.metrics}
    assert rows["qp-dls"].constraints[0].ticks_violated == 0 < rows["cf-dls"].constraints[0].ticks_violated
    header = (tmp_path / "out" / "metrics.csv").read_text().splitlines()[0]
    assert "box_width: min margin [m]" in header and "box_width: violated [ticks]" in header
