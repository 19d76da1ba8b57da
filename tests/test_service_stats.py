"""The service's control-step times over a run (cdtsqp/service/stats.py): quantiles from the
log-spaced histogram against numpy's on the same times, and the report of a served run."""

from __future__ import annotations

import math
import threading
from pathlib import Path

import numpy as np
import yaml

from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.service.client import Client
from cdtsqp.service.server import Service, ServiceConfig
from cdtsqp.service.stats import StepTimes

ROOT = Path(__file__).resolve().parents[1]


def test_quantiles_within_one_bin_above_and_merged_segments_equal_the_whole():
    rng = np.random.default_rng(5)
    for _ in range(20):
        us = rng.lognormal(mean=rng.uniform(2, 8), sigma=rng.uniform(0.05, 1.5), size=int(rng.integers(1, 5000)))
        whole, parts = StepTimes(), StepTimes()
        whole.add(us)
        for chunk in np.array_split(us, 3):
            part = StepTimes()
            part.add(chunk)
            parts.merge(part)
        assert np.array_equal(whole.counts, parts.counts) and whole.max == parts.max == us.max()
        for q in (0.5, 0.9, 0.99, 1.0):
            exact = float(np.quantile(us, q, method="inverted_cdf"))  # the ceil(q n)-th smallest time
            got = whole.quantile(q)
            assert exact <= got <= exact * 1.0101, (q, exact, got)
        s = whole.summary()
        assert s["ticks"] == us.size and s["p50"] <= s["p99"] <= s["max"] == us.max()


def test_nan_times_are_left_out_and_nothing_counted_is_said():
    t = StepTimes()
    assert t.summary() == {} and math.isnan(t.quantile(0.5))
    t.add(np.array([np.nan, 50.0, np.nan, 1e9, 0.01]))  # (a safe stop's time is a time; beyond the edges too)
    assert t.ticks == 3 and t.max == 1e9 and t.quantile(1.0) == 1e9 and t.quantile(0.01) <= 0.1


def test_a_served_run_reports_its_control_step_times(tmp_path):
    data = yaml.safe_load((ROOT / "tasks" / "nao_tray.yaml").read_text())
    data.update(duration=0.5, output=str(tmp_path))
    (tmp_path / "tray.yaml").write_text(yaml.safe_dump(data))
    sc = load_scenario(tmp_path / "tray.yaml")
    lines: list[str] = []
    svc = Service(sc, ServiceConfig(bind="udp://127.0.0.1:*", record=False, segment_ticks=40), log=lines.append)
    report = []
    th = threading.Thread(target=lambda: report.append(svc.serve(handle_signals=False)), daemon=True)
    th.start()
    compute = []
    with Client(svc.endpoint, timeout=5) as c:
        for _ in range(2):  # two sessions, each in three log segments (40 + 40 + 20 ticks)
            c.hello(sc.robot.name, sc.robot.joint_names)
            theta = sc.theta0.copy()
            for k in range(100):
                cmd = c.tick(theta, k * sc.dt)
                compute.append(cmd.compute_us)
                theta = theta + sc.dt * cmd.qdot
            c.bye()
    svc.stop()
    th.join(30)
    got = report[0].compute_us
    assert got["ticks"] == 200 and got["max"] == max(compute)
    exact = float(np.quantile(compute, 0.99, method="inverted_cdf"))
    assert exact <= got["p99"] <= exact * 1.0101
    closed = [ln for ln in lines if "closed (bye) after 100 ticks" in ln]
    assert len(closed) == 2 and all("control step p50 / p99 / max" in ln for ln in closed)
