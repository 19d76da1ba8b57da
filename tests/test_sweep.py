"""cdtsqp sweep: seeded samples, failures as rows, the local pool (a worker killed mid-sweep), an
interrupted sweep resumed without redoing finished samples, the Parquet file and its report.

Runs are 50 ticks of the NAO tray under two controllers, so the samples cost little next to the
processes' start-up; the Ray engine is tested in tests/test_sweep_ray.py.
"""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
import yaml
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp.errors import InputError, SpecError
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.scenario.sweep_spec import SweepSpec
from cdtsqp.sweep import worker
from cdtsqp.sweep.report import read_results, wilson
from cdtsqp.sweep.rows import is_timing
from cdtsqp.sweep.sampler import Sampler
from cdtsqp.sweep.sweep import prepare_job, run_sweep

TASKS = Path(__file__).resolve().parents[1] / "tasks"
CONTROLLERS = ["cf-pinv", "qp-sri"]
SWEEP = {"initial": {"mode": "around", "radius": 0.15, "margin": 0.05},
         "targets": {"tray_pose": {"position": [[-0.01, 0.01], [-0.01, 0.01], [0.0, 0.02]]},
                     "hands_apart": {"distance": [-0.02, 0.02]}},
         "gains": {"hands_apart": {"grid": [4.0, 8.0]}},
         "controllers": {"qp-sri": {"mu": [0.005, 0.02]}}}


def sweep_spec(tmp: Path, duration: float = 0.25, sweep: dict | None = SWEEP) -> Path:
    """tasks/nao_tray.yaml, short, with stiff gains and a sweep block."""
    d = yaml.safe_load((TASKS / "nao_tray.yaml").read_text())
    d["duration"] = duration
    for t in d["tasks"]:
        t["gain"] = 6.0
    d["tasks"][1]["tolerance"] = 0.012
    if sweep is not None:
        d["sweep"] = sweep
    path = tmp / "spec.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


def strip(rows: list[dict]) -> list[dict]:
    """Rows without their wall-clock columns (measured, so they differ run to run)."""
    return [{k: v for k, v in r.items() if not is_timing(k)} for r in rows]


def parquet_rows(folder: Path) -> list[dict]:
    import pyarrow.parquet as pq

    return pq.read_table(folder / "results.parquet").to_pylist()


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Path:
    return sweep_spec(tmp_path_factory.mktemp("sweep"))


@pytest.fixture(scope="module")
def reference(spec) -> list[dict]:
    """Samples 0..7, computed in this process, one after the other."""
    job = prepare_job(spec, seed=7, controllers=CONTROLLERS)
    return [r for i in range(8) for r in worker.run_sample(job, i)["rows"]]


# ------------------------------------------------------------------ sampling


def test_wilson_interval_known_values():
    assert wilson(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-5)
    assert wilson(5, 10) == pytest.approx((0.23659, 0.76341), abs=1e-5)
    assert wilson(10, 10) == pytest.approx((0.72247, 1.0), abs=1e-5)
    assert wilson(0, 0) == (0.0, 1.0)


def test_samples_come_from_seed_and_index_alone(spec):
    s = load_scenario(spec)
    a = Sampler(s, SweepSpec.model_validate(SWEEP), str(spec))
    b = Sampler(load_scenario(spec), SweepSpec.model_validate(SWEEP), str(spec))
    draws = [a.draw(3, i) for i in range(40)]
    assert draws == [b.draw(3, i) for i in reversed(range(40))][::-1]  # order of drawing does not matter
    assert draws[0] != a.draw(4, 0) and draws[0] != draws[1]
    # the generator of sample i is SeedSequence(seed).spawn(...)[i]
    child = np.random.SeedSequence(3).spawn(6)[5]
    assert np.random.default_rng(child).uniform(*[(p.lo, p.hi) for p in a.params][0]) == draws[5][a.params[0].name]
    for p in a.params:
        vals = np.array([d[p.name] for d in draws])
        if p.kind == "range":
            assert np.all((vals >= p.lo) & (vals <= p.hi)) and np.ptp(vals) > 0.5 * (p.hi - p.lo)
    assert [d["gain.hands_apart"] for d in draws[:4]] == [4.0, 8.0, 4.0, 8.0]  # a grid, by index
    r = s.robot  # every start inside the limits, a margin away, within the radius of the spec's start
    for d in draws:
        th = np.array([d[f"initial.{j}"] for j in r.joint_names])
        assert np.all(th >= r.q_min + 0.05 - 1e-12) and np.all(th <= r.q_max - 0.05 + 1e-12)
        assert np.all(np.abs(th - s.theta0) <= 0.15 + 1e-12)


def test_a_sample_spec_carries_its_values(spec):
    s = load_scenario(spec)
    smp = Sampler(s, SweepSpec.model_validate(SWEEP), str(spec))
    v = smp.draw(0, 1)
    sp = smp.spec_for(v)
    assert sp.initial == [v[f"initial.{j}"] for j in s.robot.joint_names]
    assert sp.tasks[1].target.distance == pytest.approx(0.3 + v["target.hands_apart.distance"], abs=1e-15)
    assert sp.tasks[0].target.position[2] == s.spec.tasks[0].target.position[2] + v["target.tray_pose.position[2]"]
    assert sp.tasks[1].gain == v["gain.hands_apart"]
    assert sp.controllers["qp-sri"].mu == v["qp-sri.mu"] and sp.controllers["cf-pinv"] == s.spec.controllers["cf-pinv"]


@pytest.mark.parametrize("block, field", [
    ({"targets": {"nope": {"distance": [0, 1]}}}, "sweep.targets.nope"),
    ({"targets": {"hands_apart": {"position": [[0, 1]] * 3}}}, "sweep.targets.hands_apart.position"),
    ({"targets": {"hands_apart": {"distance": [-0.5, 0.0]}}}, "sweep.targets.hands_apart.distance"),
    ({"initial": {"joints": ["Knee"]}}, "sweep.initial.joints"),
    ({"initial": {"margin": 0.9, "mode": "uniform"}}, "sweep.initial"),
    ({"controllers": {"qp-sri": {"lamda": [0, 1]}}}, "sweep.controllers.qp-sri.lamda"),
    ({"controllers": {"qp-nope": {"mu": [0, 1]}}}, "sweep.controllers.qp-nope"),
    ({"payload": [0.1, 0.2]}, "sweep.payload"),  # the spec's simulator is kinematic
    ({"gains": {"tray_pose": [0.0, 1.0]}}, "sweep.gains.tray_pose"),
])
def test_a_sweep_the_scenario_cannot_take_is_refused_naming_the_field(spec, block, field):
    with pytest.raises(SpecError) as exc:
        Sampler(load_scenario(spec), SweepSpec.model_validate(block), str(spec))
    assert exc.value.field == field and str(spec) in str(exc.value)


def test_a_bad_sweep_block_names_file_line_and_field(tmp_path):
    path = sweep_spec(tmp_path, sweep={"gains": {"tray_pose": [2.0, 1.0]}})
    with pytest.raises(SpecError) as exc:
        load_scenario(path)
    assert "sweep.gains.tray_pose" in str(exc.value) and "lo ≤ hi" in str(exc.value) and "line" in str(exc.value)
    side = tmp_path / "side.yaml"  # a separate sweep file
    side.write_text("sweep:\n  noise_seed: 1\n")
    (tmp_path / "plain").mkdir()
    with pytest.raises(SpecError) as exc:
        prepare_job(sweep_spec(tmp_path / "plain", sweep=None), sweep=side)
    assert str(side) in str(exc.value) and "noise_seed" in str(exc.value) and "line 2" in str(exc.value)


# ------------------------------------------------------------------ rows and failures


def test_every_run_is_a_row_with_the_summary_as_columns(reference):
    assert [r["controller"] for r in reference[:4]] == CONTROLLERS * 2 and len(reference) == 16
    r = reference[1]
    assert r["ok"] and r["failure"] is None and r["sample"] == 0
    assert {"p.initial.LShoulderPitch", "p.qp-sri.mu", "p.gain.hands_apart", "ticks", "converged",
            "sigma_min_min", "qdot_max", "tick_us_median", "tasks.tray_pose.final_error",
            "velocity_violations.LShoulderPitch", "converge_time"} <= set(r)
    assert r["ticks"] == 50 and r["success"] == (r["converged"] and r["ok"])
    json.dumps(reference, allow_nan=False)  # strict JSON: no NaN anywhere


def test_failing_samples_are_rows_and_the_sweep_goes_on(spec, monkeypatch):
    bad = prepare_job(spec, controllers=CONTROLLERS, sweep=SweepSpec.model_validate(
        {"controllers": {"qp-sri": {"mu": [-2.0, -1.0]}}}))  # μ > 0 is checked per sample: invalid
    rows = worker.run_sample(bad, 0)["rows"]
    assert [r["failure"] for r in rows] == ["invalid", "invalid"] and "mu" in rows[0]["failure_text"]
    slow = prepare_job(spec, controllers=CONTROLLERS, timeout=1e-9)
    assert {r["failure"] for r in worker.run_sample(slow, 0)["rows"]} == {"timeout"}

    def boom(scenario, controller, on_tick=None):
        if controller == "cf-pinv":
            raise ZeroDivisionError("float division by zero")
        return real(scenario, controller, on_tick=on_tick)

    real = worker.run_scenario
    monkeypatch.setattr(worker, "run_scenario", boom)
    rows = worker.run_sample(prepare_job(spec, controllers=CONTROLLERS), 0)["rows"]
    assert rows[0]["failure"] == "exception" and "ZeroDivisionError" in rows[0]["failure_text"]
    assert rows[1]["ok"] and not rows[0]["success"]

    from cdtsqp.sim.kinematic import KinematicSim

    class NanAfter10(KinematicSim):  # the measured Θ turns NaN at tick 10
        def step(self, qdot, dt):
            self.k = getattr(self, "k", 0) + 1
            theta = super().step(qdot, dt)
            return theta * np.nan if self.k >= 10 else theta

    def nan_sim(scenario, controller, on_tick=None):
        return real(scenario, controller, NanAfter10(scenario.robot), on_tick=on_tick)

    monkeypatch.setattr(worker, "run_scenario", nan_sim)
    rows = worker.run_sample(prepare_job(spec, controllers=CONTROLLERS), 0)["rows"]
    assert [r["failure"] for r in rows] == ["nan", "nan"] and rows[0]["ticks"] == 10
    assert "not finite" in rows[0]["failure_text"] and not rows[0]["success"]


# ------------------------------------------------------------------ the local engine


def test_dead_workers_cost_their_samples_at_most(spec, reference, tmp_path, monkeypatch):
    """SIGKILL one pool process after the first finished sample: the pool is replaced and its
    unfinished samples run again. Sample 3 kills its worker every time: it is recorded as failed
    ("worker"), and every other row equals the in-process one, bit for bit."""
    import multiprocessing as mp

    from cdtsqp.sweep import engines

    real = worker.run_sample

    def run_sample(job, index):  # (the forked workers inherit this patch)
        if index == 3:
            os._exit(3)
        return real(job, index)

    run_sample.__module__, run_sample.__qualname__ = worker.__name__, "run_sample"
    monkeypatch.setattr(worker, "run_sample", run_sample)
    monkeypatch.setattr(engines, "run_sample", run_sample)
    killed = []

    def progress(p):
        if p.done >= 1 and not killed:
            victims = [c for c in mp.active_children() if c.is_alive()]
            if victims:
                os.kill(victims[0].pid, signal.SIGKILL)
                killed.append(victims[0].pid)

    res = run_sweep(spec, 8, seed=7, controllers=CONTROLLERS, out=tmp_path / "s", workers=2, progress=progress,
                    report=False)
    assert killed and res.computed == 8 and res.failed_runs == 2
    rows = parquet_rows(tmp_path / "s")
    assert [r["failure"] for r in rows if r["sample"] == 3] == ["worker", "worker"]
    assert rows[6]["p.gain.hands_apart"] == reference[6]["p.gain.hands_apart"]  # its parameters are kept
    assert strip([r for r in rows if r["sample"] != 3]) == strip([r for r in reference if r["sample"] != 3])


def test_an_interrupted_sweep_resumes_without_redoing_samples(spec, reference, tmp_path):
    out = tmp_path / "s"

    def stop(p):
        if p.done >= 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, 8, seed=7, controllers=CONTROLLERS, out=out, workers=2, progress=stop, report=False)
    finished = {p.name: p.stat().st_mtime_ns for p in (out / "samples").glob("*.json")}
    assert len(finished) >= 3 and not list(out.glob("samples/.*part"))
    res = run_sweep(spec, 8, seed=7, controllers=CONTROLLERS, out=out, workers=2, report=False)
    assert res.resumed == len(finished) and res.computed == 8 - len(finished)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "samples").glob("*.json") if p.name in finished} == finished
    assert strip(parquet_rows(out)) == strip(reference)
    # the same command through the CLI: nothing left to run; the report, from the Parquet file alone
    r = CliRunner().invoke(app, ["sweep", str(spec), "--samples", "8", "--seed", "7", "-c", ",".join(CONTROLLERS),
                                 "--out", str(out), "--no-report"])
    assert r.exit_code == 0, r.output
    assert "8 samples × 2 controllers = 16 rows" in r.output and "0 run now, 8 resumed" in r.output
    assert not (out / "report.md").exists()
    r = CliRunner().invoke(app, ["sweep-report", str(out)])
    assert r.exit_code == 0 and "report.html" in r.output
    cols = read_results(out)
    text = (out / "report.md").read_text()
    for c in CONTROLLERS:
        m = cols["controller"] == c
        k, n = int(cols["success"][m].astype(bool).sum()), int(m.sum())
        lo, hi = wilson(k, n)
        assert f"| {c} | {n} | {k} | {k / n:.3f} [{lo:.3f}, {hi:.3f}]" in text
    for png in ("success.png", "distributions.png", "failure_maps.png", "failure_scatter.png"):
        assert (out / png).stat().st_size > 5_000, png
    assert (out / "report.html").stat().st_size > 50_000  # figures embedded
    with pytest.raises(InputError):  # another sweep (a new seed) in the same folder
        run_sweep(spec, 2, seed=8, controllers=CONTROLLERS, out=out)


def test_the_readme_sweep_block_fits_the_nao_tray():
    text = (TASKS.parent / "README.md").read_text()
    block = text.split("## Sweeps", 1)[1].split("```yaml", 1)[1].split("```", 1)[0]
    sweep = SweepSpec.model_validate(yaml.safe_load(block)["sweep"])
    s = load_scenario(TASKS / "nao_tray.yaml")
    smp = Sampler(s, sweep, "README.md")
    assert smp.grid_size == 3 * 2 * 2 and smp.spec_for(smp.draw(0, 5)).simulator.type == "kinematic"
    spec = smp.spec_for(smp.draw(0, 6))  # gains grid 6 % 3 = 0, lambda grid 0, simulator grid 1: mujoco
    assert spec.simulator.type == "mujoco" and spec.simulator.disturbance.payload.mass == smp.draw(0, 6)["payload"]
    assert spec.tasks[0].gain == 0.4 and spec.controllers["qp-dls"].lambda_ == 1.0e-4


def test_cli_bad_input_is_exit_2(spec, tmp_path):
    def cli(*args):
        return CliRunner().invoke(app, list(map(str, args)))

    for args, word in [(("--samples", 0), "--samples"), (("--samples", 2, "-c", "nope"), "nope"),
                       (("--samples", 2, "--engine", "spark"), "--engine"), (("--samples", 2, "--seed", -1), "--seed")]:
        r = cli("sweep", spec, *args, "--out", tmp_path / "o")
        assert r.exit_code == 2 and word in r.output and "Traceback" not in r.output
    r = cli("sweep-report", tmp_path)
    assert r.exit_code == 2 and "results.parquet" in r.output
