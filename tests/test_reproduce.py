"""cdtsqp reproduce: the paper's specs, the claims report, verdicts recomputed from the recordings."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from cdtsqp.cli.main import app
from runlog_factory import make_log, make_meta
from typer.testing import CliRunner

from cdtsqp.analysis import claims as C
from cdtsqp.analysis.metrics import run_metrics
from cdtsqp.analysis.reproduce import (
    EXPERIMENTS,
    PAPER_DIR,
    count_runs,
    reproduce,
    scenarios,
)
from cdtsqp.control.config import ClosedFormConfig, QpConfig
from cdtsqp.recording.bundle import read_bundle
from cdtsqp.run.runlog import RunLog
from cdtsqp.scenario.spec import load_spec

VERDICTS = {"holds", "partly holds", "does not hold", "not evaluated"}


def test_paper_specs_carry_the_papers_parameters():
    for exp in EXPERIMENTS:
        spec = load_spec(PAPER_DIR / exp.spec)
        assert spec.dt == 0.005, exp.spec
        physical = spec.simulator.type == "mujoco"
        for name, c in spec.controllers.items():
            assert isinstance(c, ClosedFormConfig), "the paper's specs hold the paper's closed forms only"
            if c.inversion == "dls":
                assert c.lambda_ == (1e-3 if physical else 1e-4), name
            if c.inversion == "sri":
                assert (c.lambda_max, c.mu, c.beta) == (1e-2, 1e-2, 1e-4), name
        main = [t.gain for t in spec.tasks if t.priority == 1]
        assert set(main) == {0.4}
        gains = {t.group or t.name: t.gain for t in spec.tasks if t.priority == 2}
        assert gains.get("joint_limits", 0.2) == 0.2 and gains.get("orientation", 0.8) == 0.8


def test_qp_twins_and_variant():
    fig3 = scenarios(EXPERIMENTS[1])[0]
    qp = fig3.spec.controllers["qp-sri"]
    assert isinstance(qp, QpConfig) and qp.priority == "strict" and (qp.lambda_max, qp.mu, qp.beta) == (1e-2, 1e-2, 1e-4)
    assert fig3.spec.controllers["qp-dls"].lambda_ == 1e-4
    with_, without = scenarios(EXPERIMENTS[3])
    assert "joint_limits" in [t.name for t in with_.tasks] and "joint_limits" not in [t.name for t in without.tasks]
    assert sorted(without.spec.controllers) == ["cf-sri-nojla", "qp-sri-nojla"]
    assert count_runs() == 19


# ------------------------------------------------------------------------------ claims on synthetic logs


def _with_err(log: RunLog, err: np.ndarray, controller: str) -> RunLog:
    arrays = {k: getattr(log, k).copy() for k in RunLog._ARRAYS}
    arrays["err"] = err
    meta = make_meta(controller=controller)
    return RunLog.from_arrays(meta, arrays, list(log.status_names), [])


def _decaying(rate: float, T: int = 400) -> tuple[RunLog, np.ndarray]:
    base = make_log(T=T)
    t = base.t[:, None]
    return base, 0.1 * np.exp(-rate * t) * np.ones((1, 2))


def test_claim_1_follows_the_numbers():
    base, fast = _decaying(8.0)
    _, slow = _decaying(4.0)
    runs = {"cf-sri": _with_err(base, fast, "cf-sri"), "cf-dls": _with_err(base, slow, "cf-dls")}
    v = C.sri_faster_than_dls(runs)
    assert v.verdict == "holds" and v.numbers["t_sri"] < v.numbers["t_dls"]
    runs = {"cf-sri": _with_err(base, slow, "cf-sri"), "cf-dls": _with_err(base, fast, "cf-dls")}
    v = C.sri_faster_than_dls(runs)
    assert v.verdict == "partly holds" and v.reason  # slower, same steady state
    assert C.sri_faster_than_dls({}).verdict == "not evaluated"


def test_claim_2_sees_a_jump():
    base, e = _decaying(6.0)
    smooth = 0.1 * np.sin(base.t)[:, None] * np.ones((1, base.qdot.shape[1]))  # [rad/s]
    arrays = {k: getattr(base, k).copy() for k in RunLog._ARRAYS}
    arrays.update(qdot=smooth, err=e)
    sri = RunLog.from_arrays(make_meta(controller="cf-sri"), arrays, list(base.status_names), [])
    tsvd = _with_err(sri, e * 3, "cf-tsvd")
    q = tsvd.qdot.copy()
    q[200:] += 0.5  # a step in the command at tick 200 ...
    s = tsvd.sigma_min.copy()
    s[:200], s[200:] = 0.02, 0.005  # ... where σ_min crosses the threshold
    arrays = {k: getattr(tsvd, k).copy() for k in RunLog._ARRAYS}
    arrays.update(qdot=q, sigma_min=s)
    tsvd = RunLog.from_arrays(tsvd.meta, arrays, list(tsvd.status_names), [])
    v = C.tsvd_worst({"cf-tsvd": tsvd, "cf-dls": sri, "cf-sri": sri})
    assert v.verdict == "holds", v.evidence
    assert v.numbers["crossings"] == 1 and v.numbers["tsvd_jump"] >= 0.5


def test_claim_6_counts_violations_beyond_noise():
    log = make_log()  # joint 0 sits 1e-3 rad past its upper limit for ticks 100–149
    arrays = {k: getattr(log, k).copy() for k in RunLog._ARRAYS}
    arrays["at_stop"][:] = False
    arrays["qdot"][100:150, 0] = -0.1  # commanded back inside: not a command violation
    meta = make_meta(controller="qp-sri", controller_config={"type": "qp"})
    qp = RunLog.from_arrays(meta, arrays, list(log.status_names), [])
    kin = C.qp_within_limits({"x": {"qp-sri": qp}}, {"x": None})
    assert kin.verdict == "does not hold" and kin.numbers["x/qp-sri"]["position_beyond_margin"] == 50
    mj = C.qp_within_limits({"x": {"qp-sri": qp}}, {"x": 5e-4})  # 1 mrad < 3σ + 3 mrad
    assert mj.verdict == "holds"
    arrays["qdot"][100:150, 0] = 0.1  # pushing further out is a violation whatever the noise
    out = RunLog.from_arrays(meta, arrays, list(log.status_names), [])
    mj = C.qp_within_limits({"x": {"qp-sri": out}}, {"x": 5e-4})
    assert mj.verdict == "does not hold" and mj.numbers["x/qp-sri"]["position_commands"] == 50


# ------------------------------------------------------------------------------ the whole command


@pytest.fixture(scope="module")
def rep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("reproduce")
    paper = tmp / "paper"
    paper.mkdir()
    for exp in EXPERIMENTS:
        d = yaml.safe_load((PAPER_DIR / exp.spec).read_text())
        d["duration"] = 1.0
        (paper / exp.spec).write_text(yaml.safe_dump(d, sort_keys=False))
    return reproduce(tmp / "out", directory=paper)


def test_report_opens_with_the_claims_table(rep):
    md = (rep.out / "report.md").read_text().splitlines()
    first_table = next(i for i, line in enumerate(md) if line.startswith("| "))
    assert md[0].startswith("# ") and first_table < 6
    assert md[first_table].startswith("| # | claim | verdict |")
    rows = [line for line in md[first_table + 2:first_table + 8]]
    assert [r.split("|")[1].strip() for r in rows] == ["1", "2", "3", "4", "5", "6"]
    assert {v.verdict for v in rep.claims} <= VERDICTS and len(rep.claims) == 6
    page = (rep.out / "report.html").read_text()
    assert "<table>" in page.split("<h2>")[0]  # the claims table comes before the first section
    assert "data:image/png;base64," in page
    for exp in EXPERIMENTS:
        assert (rep.out / exp.key / "report.html").is_file() and (rep.out / exp.key / "runs.rrd").is_file()


def test_claims_json_and_numbers_from_the_recordings(rep):
    doc = json.loads((rep.out / "claims.json").read_text())
    assert [c["key"] for c in doc["claims"]] == ["1", "2", "3", "4", "5", "6"]
    fig2 = {g.meta.controller: g for g in read_bundle(rep.out / "fig2" / "runs.rrd")}
    assert sorted(fig2) == ["cf-dls", "cf-sri", "qp-dls", "qp-sri"]
    c1 = doc["claims"][0]["numbers"]
    for key, name in (("t_sri", "cf-sri"), ("t_dls", "cf-dls")):
        t = run_metrics(fig2[name]).converge_time
        assert c1[key] == t  # None (never) or the same number
    assert c1["ss_sri"] == pytest.approx(C.steady_normalized(fig2["cf-sri"]), rel=1e-15)
    fig4 = {g.meta.controller: g for g in read_bundle(rep.out / "fig4" / "runs.rrd")}
    c3 = doc["claims"][2]["numbers"]
    assert c3["sigma_min_sri"] == float(np.nanmin(fig4["cf-sri"].sigma_min))
    assert c3["sigma_min_dls"] == float(np.nanmin(fig4["cf-dls"].sigma_min))
    fig5 = {g.meta.controller: g for g in read_bundle(rep.out / "fig5_6" / "runs.rrd")}
    assert sorted(fig5) == ["cf-sri", "cf-sri-nojla", "qp-sri", "qp-sri-nojla"]
    c5 = doc["claims"][4]["numbers"]["fig2"]
    k = round(c5["window_s"] / fig2["cf-sri"].meta.dt)
    assert k > 0
    assert c5["max_dqdot"] == float(np.max(np.abs(fig2["cf-sri"].qdot[:k] - fig2["qp-sri"].qdot[:k])))


def test_reproduce_refuses_a_non_empty_output(tmp_path):
    (tmp_path / "x").write_text("mine")
    r = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "--force" in r.output
