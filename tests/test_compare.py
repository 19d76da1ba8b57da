"""cdtsqp compare: the files it writes, numbers recomputed from its recording, bad input → exit 2."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp.analysis.compare import compare, prepare_output
from cdtsqp.analysis.metrics import run_metrics, steady_window
from cdtsqp.errors import InputError
from cdtsqp.recording.bundle import read_bundle

TASKS = Path(__file__).resolve().parents[1] / "tasks"
CONTROLLERS = ["cf-dls", "cf-sri", "qp-sri"]


def short_spec(tmp: Path, duration: float = 0.6, **over) -> Path:
    """tasks/nao_tray.yaml with an uneven start (so the laws differ) and a short duration."""
    d = yaml.safe_load((TASKS / "nao_tray.yaml").read_text())
    d["duration"] = duration
    d["initial"] = {"LShoulderPitch": 0.6, "LShoulderRoll": 0.3, "LElbowRoll": -0.6,
                    "RShoulderPitch": 1.0, "RShoulderRoll": -0.1, "RElbowRoll": 1.1}
    d["tasks"][1]["tolerance"] = 0.012  # hands_apart converges within the short run: a finite time
    d.update(over)
    path = tmp / "spec.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("compare")
    return compare(short_spec(tmp), CONTROLLERS, out=tmp / "out")


def test_writes_every_file(result):
    out = result.out
    for name in ("report.md", "report.html", "metrics.csv", "metrics.json", "runs.rrd", "errors.png",
                 "sigma_min.png", "damping.png", "joints.png", "qdot.png", "tick.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 6  # self-contained: every plot embedded
    assert ".png'" not in page and '.png"' not in page
    md = (out / "report.md").read_text()
    assert all(f"]({k}.png)" in md for k in ("errors", "sigma_min", "joints", "qdot", "tick", "damping"))
    assert all(c in md for c in CONTROLLERS)
    assert "Anomaly flags" in md and "Provenance" in md and "commit" in md  # in every report


def test_metrics_json_equal_recomputed_from_the_recording(result):
    doc = json.loads((result.out / "metrics.json").read_text())
    rows = {r["controller"]: r for r in doc["controllers"]}
    logs = {g.meta.controller: g for g in read_bundle(result.out / "runs.rrd")}
    assert sorted(logs) == sorted(CONTROLLERS) == sorted(rows)
    for name, log in logs.items():
        row = rows[name]
        assert log.ticks == row["ticks"] == 120
        # recomputed here from the recorded arrays, not through the library's metrics
        assert row["qdot_max"] == pytest.approx(float(np.abs(log.qdot).max()), rel=0, abs=0)
        assert row["tick_us_median"] == float(np.median(log.tick_us))
        assert row["tick_us_p99"] == float(np.percentile(log.tick_us, 99))
        assert row["sigma_min_min"] == float(np.nanmin(log.sigma_min))
        for j, task in enumerate(log.meta.task_names):
            e, tol = log.err[:, j], log.meta.tolerances[task]
            steady = float(np.median(e[steady_window(log.ticks)]))
            assert row["tasks"][task]["steady_state_error"] == steady
            above = np.flatnonzero(e > tol)
            expected = None if above.size and above[-1] == log.ticks - 1 else (
                float(log.t[above[-1] + 1] - log.t[0]) if above.size else 0.0)
            assert row["tasks"][task]["converge_time"] == expected
        # and the library's own function agrees with the file
        assert run_metrics(log).to_dict() == row
    # at least one task converged at a non-trivial time in some run, so the check above bites
    assert any(t["converge_time"] not in (None, 0.0) for r in rows.values() for t in r["tasks"].values())


def test_csv_rows_match_json(result):
    doc = json.loads((result.out / "metrics.json").read_text())
    with (result.out / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["controller"] for r in rows] == [r["controller"] for r in doc["controllers"]]
    for r, j in zip(rows, doc["controllers"]):
        assert float(r["max |qdot| [rad/s]"]) == j["qdot_max"]
        assert float(r["tick median [us]"]) == j["tick_us_median"]
        for task, t in j["tasks"].items():
            cell = r[f"{task}: steady-state error [{t['unit']}]"]
            assert float(cell) == t["steady_state_error"]


def test_laws_differ_from_an_uneven_start(result):
    """The uneven start breaks the mirror symmetry: DLS and SRI do not compute the same q̇."""
    m = {r.controller: r for r in result.metrics}
    assert not math.isclose(m["cf-dls"].qdot_max, m["cf-sri"].qdot_max, rel_tol=1e-6)


# ------------------------------------------------------------------------------ bad input


def _cli(*args):
    return CliRunner().invoke(app, list(map(str, args)))


def test_unknown_controller_is_exit_2(tmp_path):
    r = _cli("compare", short_spec(tmp_path), "--controllers", "cf-sri,nope", "--out", tmp_path / "o")
    assert r.exit_code == 2
    assert "nope" in r.output and "cf-sri" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "o").exists()  # refused before anything was written


def test_spec_without_controllers_is_exit_2(tmp_path):
    r = _cli("compare", short_spec(tmp_path, controllers={}), "--out", tmp_path / "o")
    assert r.exit_code == 2
    assert "controllers" in r.output and "Traceback" not in r.output


def test_non_empty_output_refused_unless_force(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    spec = short_spec(tmp_path, duration=0.1)
    r = _cli("compare", spec, "-c", "cf-sri", "--out", out)
    assert r.exit_code == 2 and "--force" in r.output and "1 entry" in r.output
    r = _cli("compare", spec, "-c", "cf-sri", "--out", out, "--force")
    assert r.exit_code == 0, r.output
    assert (out / "report.html").is_file() and (out / "keep.txt").read_text() == "mine"


def test_output_that_is_a_file_or_read_only_is_exit_2(tmp_path):
    spec = short_spec(tmp_path, duration=0.1)
    f = tmp_path / "file"
    f.write_text("x")
    r = _cli("compare", spec, "-c", "cf-sri", "--out", f)
    assert r.exit_code == 2 and "a directory" in r.output
    # a directory nobody may write to: /sys refuses even root
    r = _cli("compare", spec, "-c", "cf-sri", "--out", "/sys/cdtsqp-compare-test")
    assert r.exit_code == 2 and "writable" in r.output


def test_prepare_output_read_only_directory(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if _can_write(ro):
            pytest.skip("running as root: permissions do not stop writes")
        with pytest.raises(InputError, match="writable"):
            prepare_output(ro / "sub", "x")
    finally:
        ro.chmod(0o700)


def _can_write(d: Path) -> bool:
    try:
        (d / ".probe").write_text("")
        (d / ".probe").unlink()
        return True
    except OSError:
        return False


def test_unknown_simulator_override_is_exit_2(tmp_path):
    r = _cli("compare", short_spec(tmp_path, duration=0.1), "--sim", "gazebo", "--out", tmp_path / "o")
    assert r.exit_code == 2 and "Traceback" not in r.output


def test_missing_spec_is_exit_2(tmp_path):
    r = _cli("compare", tmp_path / "none.yaml", "--out", tmp_path / "o")
    assert r.exit_code == 2
    shutil.rmtree(tmp_path / "o", ignore_errors=True)
