"""cdtsqp bench: stage timings add up, synthetic chains load, JSON output, bad robot → exit 2."""

from __future__ import annotations

import json

import numpy as np
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp.analysis.bench import STAGES, synthetic_scenario, time_ticks


def test_synthetic_chains_run(tmp_path):
    s = synthetic_scenario(5, tmp_path)
    assert s.robot.n == 10 and len(s.robot.arm_joints[0]) == 5
    st, fb = time_ticks(s, "cf-sri", ticks=30, warmup=5)
    assert st.shape == (30, len(STAGES)) and fb == 0
    assert np.all(st[:, STAGES.index("solver")] == 0)  # a closed form has no solver time
    assert np.all(st[:, [0, 1, 2, 3]] > 0)


def test_bench_json_and_bad_robot():
    r = CliRunner().invoke(app, ["bench", "--robot", "nao", "--ticks", "100", "--warmup", "10", "--solver", "daqp", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["scaling"] == [] and doc["ticks"] == 100 and doc["memory"]["max_rss_mb"] > 0
    labels = [c["controller"] for c in doc["cases"]]
    assert "closed_form sri" in labels and "qp sri daqp" in labels
    for c in doc["cases"]:
        assert c["n"] == 10 and set(c["stages"]) == set(STAGES)
        assert sum(v["median"] for v in c["stages"].values()) > 0.5 * c["total"]["median"]
        # the solver's share of the tick: none for the closed form, some (not all) when every tick is solved
        if c["controller"].startswith("closed_form"):
            assert c["solver_share"] == 0.0
        elif c["controller"] == "qp sri daqp":
            assert 0.0 < c["solver_share"] < 1.0
    r = CliRunner().invoke(app, ["bench", "--robot", "atlas"])
    assert r.exit_code == 2 and "nao" in r.output
    r = CliRunner().invoke(app, ["bench", "--robot", "nao", "--solver", "gurobi"])
    assert r.exit_code == 2 and "daqp" in r.output


def test_constraint_bench_times_the_tick_with_and_without():
    from cdtsqp.analysis.bench_constraints import constraint_bench

    doc = constraint_bench(ticks=200, warmup=20)
    assert doc["pairs"] == 121 and doc["ticks"] > 50 and doc["active_pairs_median"] >= 10
    assert doc["with"]["median"] > 0 and doc["without"]["median"] > 0 and doc["ratio_median"] > 0


def test_bench_times_a_users_own_spec_and_its_controllers(tmp_path):
    """``cdtsqp bench SPEC``: the spec's controllers as it writes them (a name only it has), no
    shipped case, no scaling; --controller picks some; the report has no memory section."""
    import yaml

    from cdtsqp.data import TASKS_DIR

    spec = yaml.safe_load((TASKS_DIR / "nao_tray.yaml").read_text())
    spec["name"] = "mine"
    spec["controllers"] = {"my-qp": {"type": "qp", "damping": "dls", "lambda": 1e-3, "solver": "daqp",
                                     "shortcut": False}, "my-cf": {"type": "closed_form", "inversion": "sri"}}
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    r = CliRunner().invoke(app, ["bench", str(path), "--ticks", "100", "--warmup", "10", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["specs"] == [str(path)] and doc["scaling"] == [] and doc["memory"] == {} and doc["trajectory"] == []
    assert [c["controller"] for c in doc["cases"]] == ["mine · my-qp", "mine · my-cf"]
    qp, cf = doc["cases"]
    assert qp["n"] == 10 and set(qp["stages"]) == set(STAGES) and qp["control_step"]["median"] > 0
    assert 0.0 < qp["solver_share"] < 1.0 and cf["solver_share"] == 0.0  # every tick solved / a closed form
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["bench", "nao_tray_priority", "-c", "qp-sri", "--ticks", "100", "--warmup", "10",
                                 "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "per-tick breakdown" in r.output and "growth with size" not in r.output and "memory" not in r.output
    doc = json.loads((out / "bench.json").read_text())
    assert [c["controller"] for c in doc["cases"]] == ["nao_tray_priority · qp-sri"]
    assert "nao_tray_priority.yaml" in (out / "report.md").read_text()


def test_bench_spec_errors_name_what_was_expected(tmp_path):
    r = CliRunner().invoke(app, ["bench", "nao_tray", "-c", "qp-sri,nope"])
    assert r.exit_code == 2 and "nao_tray.yaml" in r.output and "'nope'" in r.output and "cf-sri" in r.output
    r = CliRunner().invoke(app, ["bench", "-c", "qp-sri"])
    assert r.exit_code == 2 and "--controller" in r.output and "SPEC" in r.output
    r = CliRunner().invoke(app, ["bench", "nao_tray", "--robot", "nao"])
    assert r.exit_code == 2 and "--robot" in r.output
    r = CliRunner().invoke(app, ["bench", str(tmp_path / "missing.yaml")])
    assert r.exit_code == 2 and "missing.yaml" in r.output
