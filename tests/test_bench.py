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
