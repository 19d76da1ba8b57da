"""cdtsqp reproduce: the paper's specs, one verdict per claim sentence, every verdict recomputed from the recordings."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml
from cdtsqp.cli.main import app
from runlog_factory import make_log, make_meta
from typer.testing import CliRunner

from cdtsqp.analysis import claims as C
from cdtsqp.analysis.reproduce import (
    EXPERIMENTS,
    LAW8,
    NOJLA,
    PAPER_DIR,
    count_runs,
    evaluate,
    grouped,
    reproduce,
    scenarios,
)
from cdtsqp.control.config import ClosedFormConfig, QpConfig
from cdtsqp.recording.bundle import read_bundle
from cdtsqp.run.runlog import RunLog
from cdtsqp.scenario.reach import check_reach
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.scenario.spec import load_spec

EXP = {e.key: e for e in EXPERIMENTS}


def test_paper_specs_carry_the_papers_parameters():
    for exp in EXPERIMENTS:
        spec = load_spec(PAPER_DIR / exp.spec)
        assert spec.dt == 0.005, exp.spec
        physical = spec.simulator.type == "mujoco"
        for name, c in spec.controllers.items():
            assert isinstance(c, ClosedFormConfig), "the paper's specs hold the paper's closed forms only"
            if c.inversion == "dls" and "-l" not in name:  # cf-dls-l1e-2 …: the λ sweep of Fig. 2
                assert c.lambda_ == (1e-3 if physical else 1e-4), name
            if c.inversion == "sri":
                assert (c.lambda_max, c.mu, c.beta) == (1e-2, 1e-2, 1e-4), name
        main = [t.gain for t in spec.tasks if t.priority == 1]
        assert set(main) == {0.4}
        gains = {t.group or t.name: t.gain for t in spec.tasks if t.priority == 2}
        assert all(gains.get(k, g) == g for k, g in (("joint_limits", 0.2), ("joint_centre", 0.2), ("orientation", 0.8)))


def test_specs_record_the_reach_check_they_pass():
    """Every paper spec records its bounded-IK check; recomputed, it agrees (and the targets are reachable)."""
    for exp in EXPERIMENTS:
        s = load_scenario(PAPER_DIR / exp.spec)
        rec, got = s.spec.reach, check_reach(s)
        assert rec is not None, exp.spec
        assert got.reachable and rec.reachable, exp.spec
        assert got.sigma_min == pytest.approx(rec.sigma_min, rel=0.05, abs=1e-9), exp.spec
        assert got.limit_margin == pytest.approx(rec.limit_margin, abs=0.01), exp.spec
    assert load_spec(PAPER_DIR / "fig2_mirrored_singular.yaml").reach.sigma_min < 1e-6  # singular by design
    assert load_spec(PAPER_DIR / "fig2_dls_vs_sri.yaml").reach.sigma_min > 1e-3


def test_twin_variants_and_seeds():
    fig2 = scenarios(EXP["fig2"])[0]
    qp = fig2.spec.controllers["qp-sri"]
    assert isinstance(qp, QpConfig) and qp.shortcut is False and qp.priority == "soft"
    assert (qp.lambda_max, qp.mu, qp.beta) == (1e-2, 1e-2, 1e-4)
    assert scenarios(EXP["fig3"])[0].spec.controllers["qp-sri"].priority == "strict"
    scs = scenarios(EXP["fig5_6"])
    names = [n for s in scs for n in s.spec.controllers]
    assert {"cf-sri", "qp-sri", f"cf-sri{NOJLA}", f"qp-sri{NOJLA}", f"cf-sri{LAW8}"} <= set(names)
    assert {f"cf-sri.s{k}" for k in (2, 3, 4, 5)} <= set(names) and f"cf-sri{NOJLA}.s5" in names
    law8 = next(s for s in scs if f"cf-sri{LAW8}" in s.spec.controllers)
    assert [t.name for t in law8.tasks if t.priority == 2] == ["joint_limits"]
    seeded = next(s for s in scs if "cf-sri.s3" in s.spec.controllers)
    assert seeded.spec.simulator.seed == 3
    assert grouped({"a.s3": 3, "b-nojla.s2": 4, "a": 1, "a.s2": 2}) == {"a": [1, 2, 3], "b-nojla": [4]}
    assert count_runs() == sum(len(s.spec.controllers) for e in EXPERIMENTS for s in scenarios(e))


# ------------------------------------------------------------------------------ the verdict rules on synthetic logs


def _decaying(rate: float, T: int = 600, level: float = 0.1, seed: int = 0) -> RunLog:
    base = make_log(T=T, seed=seed)
    arrays = {k: getattr(base, k).copy() for k in RunLog._ARRAYS}
    arrays["err"] = level * np.exp(-rate * base.t[:, None]) * np.ones((1, 2))
    return RunLog.from_arrays(make_meta(), arrays, list(base.status_names), [])


TASKS = ["absolute pose", "rel/translation"]


def test_decide_has_three_outcomes():
    assert C.decide(1.0, 0.5) == "holds" and C.decide(-1.0, 0.5) == "does not hold"
    assert C.decide(0.2, 0.5) == "inconclusive" and C.decide(math.nan, 0.5) == "inconclusive"


def test_faster_follows_the_times_and_the_noise_margin():
    runs = {"sri": [_decaying(8.0)], "dls": [_decaying(4.0)]}
    v = C.faster("x", "Fig. 2", "c", "s.yaml", runs, "sri", "dls", TASKS)
    assert v.outcome == "holds" and v.value == pytest.approx(C.time_to(runs["dls"][0], TASKS, 0.01)
                                                             - C.time_to(runs["sri"][0], TASKS, 0.01))
    assert C.faster("x", "", "c", "s", runs, "dls", "sri", TASKS).outcome == "does not hold"
    same = {"a": [_decaying(6.0)], "b": [_decaying(6.0)]}
    assert C.faster("x", "", "c", "s", same, "a", "b", TASKS).outcome == "inconclusive"
    # over seeds the margin is the spread: a 0.1 s mean difference with ±1 s noise is inconclusive
    a = [_decaying(6.0 + d) for d in (-2.0, 2.0, -1.0, 1.5, 0.0)]
    b = [_decaying(6.0 + d) for d in (1.0, -2.0, 2.0, -1.0, 0.3)]
    v = C.faster("x", "", "c", "s", {"a": a, "b": b}, "a", "b", TASKS)
    assert v.outcome == "inconclusive" and v.margin > abs(v.value)
    assert C.faster("x", "", "c", "s", {}, "a", "b", TASKS).outcome == "not evaluated"


def test_a_still_decaying_run_makes_convergence_inconclusive():
    slow = _decaying(0.5, level=10.0)  # ends far above tolerance, still falling
    fast = _decaying(8.0)
    assert C.both_converge("x", "", "c", "s", {"f": [fast]}, ["f"], TASKS).outcome == "holds"
    v = C.both_converge("x", "", "c", "s", {"f": [fast], "s": [slow]}, ["f", "s"], TASKS)
    assert v.outcome == "inconclusive" and v.numbers["still_decaying"] == ["s"]
    assert C.both_converge("x", "", "c", "s", {"s": [slow]}, ["s"], TASKS, expect=False).outcome == "holds"


def test_qp_match_refuses_to_compare_the_shortcut_with_itself():
    a = _decaying(6.0)
    meta = make_meta(controller="qp-sri", controller_config={"type": "qp", "shortcut": True})
    b = RunLog.from_arrays(meta, {k: getattr(a, k).copy() for k in RunLog._ARRAYS}, list(a.status_names), [])
    v = C.qp_matches("Q1", "s", {"cf-sri": [a], "qp-sri": [b]}, "cf-sri", "qp-sri")
    assert v.outcome == "inconclusive" and "itself" in v.evidence


# ------------------------------------------------------------------------------ a reduced reproduce


@pytest.fixture(scope="module")
def rep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("reproduce")
    paper = tmp / "paper"
    paper.mkdir()
    for exp in EXPERIMENTS:
        d = yaml.safe_load((PAPER_DIR / exp.spec).read_text())
        d["duration"] = 0.5
        (paper / exp.spec).write_text(yaml.safe_dump(d, sort_keys=False))
    exps = tuple(dataclasses.replace(e, seeds=e.seeds[:1]) for e in EXPERIMENTS)  # two seeds, not five
    return reproduce(tmp / "out", directory=paper, experiments=exps), paper, exps


def test_report_opens_with_the_claims_table(rep):
    r, _, exps = rep
    md = (r.out / "report.md").read_text().splitlines()
    first = next(i for i, line in enumerate(md) if line.startswith("| "))
    assert md[0].startswith("# ") and first < 6
    assert md[first].startswith("| # | figure | claim | outcome | metric | value | threshold | margin | spec |")
    keys = [line.split("|")[1].strip() for line in md[first + 2:first + 2 + len(r.claims)]]
    assert keys == [v.key for v in r.claims] and len(set(keys)) == len(keys) >= 20
    assert {v.outcome for v in r.claims} <= set(C.OUTCOMES)
    page = (r.out / "report.html").read_text()
    assert "<table>" in page.split("<h2>")[0] and "Provenance" in page and "Anomaly flags" in page
    for exp in exps:
        assert (r.out / exp.key / "report.html").is_file() and (r.out / exp.key / "runs.rrd").is_file()


def test_every_experiment_has_its_paper_figure_flags_and_provenance(rep):
    """paper.png/.svg/.pdf per experiment, linked from both reports; anomaly flags and provenance in each report."""
    r, _, exps = rep
    top = (r.out / "report.md").read_text()
    for exp in exps:
        d = r.out / exp.key
        assert (d / "paper.png").read_bytes()[:4] == b"\x89PNG" and (d / "paper.pdf").read_bytes()[:5] == b"%PDF-"
        assert b"<svg" in (d / "paper.svg").read_bytes()[:400]
        md = (d / "report.md").read_text()
        assert "](paper.png)" in md and "paper.svg" in md and "paper.pdf" in md
        assert f"]({exp.key}/paper.png)" in top
        assert "Anomaly flags" in md and "Provenance" in md and "commit" in md
        assert not (d / "tick.png").exists() and (d / "joints.png").is_file() == exp.joints  # what the report needs


def test_every_verdict_recomputed_from_the_recordings(rep):
    """Read every run back from the experiments' runs.rrd, recompute every row, compare with claims.json."""
    r, paper, exps = rep
    doc = json.loads((r.out / "claims.json").read_text())
    runs, tasks, noise, reach = {}, {}, {}, {}
    for exp in exps:
        logs = {g.meta.controller: g for g in read_bundle(r.out / exp.key / "runs.rrd")}
        runs[exp.key] = grouped(logs)
        s = load_scenario(paper / exp.spec)
        tasks[exp.key] = ([t.name for t in s.tasks if t.priority == 1 and math.isfinite(t.tolerance)],
                          [t.name for t in s.tasks if t.priority == 2 and math.isfinite(t.tolerance)])
        noise[exp.key] = 5e-4 if s.spec.simulator.type == "mujoco" else None
        reach[exp.spec] = s.spec.reach.reachable
    again = evaluate(runs, tasks, noise, reach)
    assert [v.key for v in again] == [c["key"] for c in doc["claims"]]
    for v, c in zip(again, doc["claims"]):
        assert v.outcome == c["outcome"], v.key
        if v.value is None or not math.isfinite(v.value):
            assert c["value"] is None, v.key
        else:
            assert c["value"] == pytest.approx(v.value, rel=1e-12, abs=1e-15), v.key
    q1 = next(c for c in doc["claims"] if c["key"] == "Q1")
    assert q1["numbers"]["solved"] > 0  # the QP solver really ran (shortcut off)
    assert len(runs["fig4"]["cf-sri"]) == 2  # two seeds


def test_reproduce_refuses_a_non_empty_output(tmp_path):
    (tmp_path / "x").write_text("mine")
    r = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "--force" in r.output
    r = CliRunner().invoke(app, ["reproduce", "--only", "fig9", "--out", str(tmp_path / "new")])
    assert r.exit_code == 2 and "--only" in r.output and "fig5_6" in r.output
    assert not (tmp_path / "new").exists()
