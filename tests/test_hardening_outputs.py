"""Nothing lost, nothing escapes, nothing crashes (issue 12; docs/design.md §7).

Every output path is checked before any tick is computed (exit 2, one paragraph, no traceback,
nothing written, nothing overwritten); names that become file names are safe names; a run cut
short by SIGINT/SIGTERM or by a crashing controller keeps a readable recording marked
incomplete; the runner turns any exception of one controller into a clean stop.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp.errors import InputError
from cdtsqp.recording.bundle import write_bundle
from cdtsqp.recording.paths import atomic_path, check_file, check_folder, safe_name
from cdtsqp.recording.reader import read_recording
from cdtsqp.recording.recorder import write_recording
from cdtsqp.run import runner as R
from cdtsqp.scenario.scenario import Scenario, load_scenario
from runlog_factory import make_log

TASKS = Path(__file__).resolve().parents[1] / "tasks"
cli = CliRunner()


def _spec(tmp_path: Path, name: str = "box", duration: float = 0.05, controllers: dict | None = None,
          **changes) -> Path:
    data = yaml.safe_load((TASKS / "panda_box.yaml").read_text())
    data.update({"name": name, "duration": duration, "output": str(tmp_path / "out"), **changes})
    if controllers is not None:
        data["controllers"] = controllers
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(data))
    return spec


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _refused(r, *words: str) -> None:
    """Exit 2 with one paragraph naming ``words``, no traceback."""
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and r.exception is None or isinstance(r.exception, SystemExit)
    text = r.output.strip()
    assert text.startswith("error:") and "\n\n" not in text, text
    for w in words:
        assert w in text, (w, text)


@pytest.fixture
def no_runs(monkeypatch):
    """Fail the test if a run is computed (the checks come first)."""
    def boom(*a, **k):
        raise AssertionError("a run was computed before the outputs were checked")
    monkeypatch.setattr(R, "run", boom)


# --- names used in file names ---------------------------------------------------------------

@pytest.mark.parametrize("name", ["../../../x", "/tmp/abs", ".hidden", "a/b", "x y", "a\\b", ""])
def test_unsafe_spec_name_is_refused_and_writes_nothing(tmp_path, no_runs, name):
    spec = _spec(tmp_path, name=name)
    before = _files(tmp_path)
    r = cli.invoke(app, ["run", str(spec), "-c", "cf-dls"])
    _refused(r, "'name'")
    assert _files(tmp_path) == before and not (tmp_path / "out").exists()
    assert not list(tmp_path.parent.glob("x-*.rrd"))


@pytest.mark.parametrize("ctrl", ["../../../../tmp/y", "a/b", ".dot", "white space"])
def test_unsafe_controller_name_is_refused_and_writes_nothing(tmp_path, no_runs, ctrl):
    spec = _spec(tmp_path, controllers={ctrl: {"type": "closed_form", "inversion": "dls", "lambda": 0.01}})
    before = _files(tmp_path)
    r = cli.invoke(app, ["run", str(spec), "--rrd", str(tmp_path / "out" / "r.rrd")])
    _refused(r, "'controllers'")
    assert _files(tmp_path) == before and not (tmp_path / "out").exists()
    assert not Path("/tmp/y").exists() or not list(Path("/tmp/y").glob("*.rrd"))


def test_safe_name_accepts_the_shipped_names():
    for n in ("panda_box", "cf-sri", "qp.sri_2", "fig2_dls_vs_sri"):
        assert safe_name(n, "spec", "name") == n
    for bad in ("..", "../a", "a\x00b", "a" * 200, 3):
        with pytest.raises(InputError, match="field 'name'"):
            safe_name(bad, "spec", "name")


# --- paths: exists, file/folder mix-ups, not writable ----------------------------------------

def test_existing_rrd_is_not_replaced_without_force(tmp_path, no_runs):
    spec = _spec(tmp_path)
    for target in (tmp_path / "keep.rrd", tmp_path / "keep"):
        target.write_bytes(b"precious")
        r = cli.invoke(app, ["run", str(spec), "-c", "cf-dls", "--rrd", str(target)])
        _refused(r, "--rrd", "exists", "--force")
        assert target.read_bytes() == b"precious"


def test_force_replaces_an_existing_rrd(tmp_path):
    spec = _spec(tmp_path)
    target = tmp_path / "r.rrd"
    target.write_bytes(b"old")
    r = cli.invoke(app, ["run", str(spec), "-c", "cf-dls", "--rrd", str(target), "--force"])
    assert r.exit_code == 0, r.output
    assert read_recording(target).ticks == 10
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


@pytest.mark.parametrize("case", ["out-is-file", "rrd-is-folder", "rrd-parent-is-file", "spec-output-is-file",
                                  "out-below-file"])
def test_file_where_a_folder_is_needed_and_the_reverse(tmp_path, no_runs, case):
    afile = tmp_path / "afile"
    afile.write_text("keep")
    (tmp_path / "adir").mkdir()
    spec = _spec(tmp_path, **({"output": str(afile)} if case == "spec-output-is-file" else {}))
    args, words = {
        "out-is-file": (["--out", str(afile)], ["--out", "a folder"]),
        "rrd-is-folder": (["--rrd", str(tmp_path / "adir")], ["--rrd", "which is a folder"]),
        "rrd-parent-is-file": (["--rrd", str(afile / "r.rrd")], ["--rrd", "a folder"]),
        "spec-output-is-file": ([], ["'output'", "a folder"]),
        "out-below-file": (["--out", str(afile / "sub" / "dir")], ["--out", "a folder"]),
    }[case]
    before = _files(tmp_path)
    r = cli.invoke(app, ["run", str(spec), "-c", "cf-dls", *args])
    _refused(r, *words)
    assert _files(tmp_path) == before


@pytest.mark.parametrize("option", ["--out", "--rrd"])
def test_unwritable_output_is_refused_before_the_run(tmp_path, no_runs, option):
    spec = _spec(tmp_path)
    target = "/sys/cdtsqp-test/r.rrd" if option == "--rrd" else "/sys/cdtsqp-test"
    r = cli.invoke(app, ["run", str(spec), "-c", "cf-dls", option, target])
    _refused(r, option, "writable")


def test_read_only_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        try:
            (ro / "probe").write_text("")
            (ro / "probe").unlink()
            pytest.skip("running as root: permissions do not stop writes")
        except OSError:
            pass
        with pytest.raises(InputError, match="writable"):
            check_folder(ro / "sub", "--out")
        with pytest.raises(InputError, match="writable"):
            check_file(ro / "r.rrd", "--rrd")
    finally:
        ro.chmod(0o700)


@pytest.mark.parametrize("command", ["compare", "bench"])
def test_compare_and_bench_out_checked_first(tmp_path, monkeypatch, command):
    import cdtsqp.analysis.compare as C

    monkeypatch.setattr(C, "run_controllers", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    afile = tmp_path / "afile"
    afile.write_text("keep")
    full = tmp_path / "full"
    full.mkdir()
    (full / "report.md").write_text("keep")
    args = ["compare", str(_spec(tmp_path)), "-c", "cf-dls"] if command == "compare" else ["bench", "--robot", "nao"]
    for out, words in ((afile, ["--out", "a directory"]), (full, ["--out", "--force"]),
                       (afile / "sub", ["--out", "a folder"]), (Path("/sys/cdtsqp-x"), ["--out", "writable"])):
        r = cli.invoke(app, [*args, "--out", str(out)])
        _refused(r, *words)
    assert afile.read_text() == "keep" and (full / "report.md").read_text() == "keep"


# --- inspect ---------------------------------------------------------------------------------

@pytest.fixture
def rec(tmp_path):
    return write_recording(make_log(T=20), tmp_path / "a.rrd")


def test_inspect_csv_into_a_file_or_over_existing_csv(tmp_path, rec):
    afile = tmp_path / "afile"
    afile.write_text("keep")
    for target, words in ((afile, ["--csv", "a folder"]), (afile / "sub", ["--csv", "a folder"]),
                          (Path("/sys/cdtsqp-csv"), ["--csv", "writable"])):
        r = cli.invoke(app, ["inspect", str(rec), "--csv", str(target)])
        _refused(r, *words)
    assert afile.read_text() == "keep"
    d = tmp_path / "csv"
    d.mkdir()
    (d / "joints.csv").write_text("keep")
    r = cli.invoke(app, ["inspect", str(rec), "--csv", str(d)])
    _refused(r, "--csv", "exists", "--force")
    assert (d / "joints.csv").read_text() == "keep" and not (d / "tasks.csv").exists()
    r = cli.invoke(app, ["inspect", str(rec), "--csv", str(d), "--force"])
    assert r.exit_code == 0, r.output
    assert (d / "joints.csv").read_text().startswith("tick,")


@pytest.mark.parametrize("version", ['"2"', "1.5", "null", "true", '[2]'])
def test_inspect_non_integer_format_version_is_exit_2(tmp_path, monkeypatch, version):
    import cdtsqp.recording.recorder as W

    real = W.meta_document

    def bad(log):
        doc = json.loads(real(log))
        doc["format_version"] = json.loads(version)
        return json.dumps(doc)
    monkeypatch.setattr(W, "meta_document", bad)
    path = write_recording(make_log(T=5), tmp_path / "v.rrd")
    r = cli.invoke(app, ["inspect", str(path)])
    _refused(r, str(path), "format_version", "integer")


def test_inspect_reads_every_run_of_a_bundle(tmp_path):
    logs = [make_log(T=15), make_log(T=25)]
    logs[1].meta.controller = "cf-dls"
    bundle = write_bundle(logs, tmp_path / "runs.rrd")
    r = cli.invoke(app, ["inspect", str(bundle), "--json"])
    assert r.exit_code == 0, r.output
    docs = json.loads(r.output)["recordings"]
    assert {d["meta"]["controller"]: d["summary"]["ticks"] for d in docs} == {"qp-sri": 15, "cf-dls": 25}
    table = cli.invoke(app, ["inspect", str(bundle), "--wide", "--csv", str(tmp_path / "csv")])
    assert table.exit_code == 0 and "qp-sri" in table.output and "cf-dls" in table.output
    assert sorted(p.name for p in (tmp_path / "csv").iterdir()) == ["runs-cf-dls", "runs-qp-sri"]


# --- small CLI holes -------------------------------------------------------------------------

@pytest.mark.parametrize("via", ["garbage://x", "tcp://", "tcp://host", "http://h:1", "tcp://h:99999", " "])
def test_run_via_garbage_is_exit_2(tmp_path, no_runs, via):
    r = cli.invoke(app, ["run", str(_spec(tmp_path)), "-c", "cf-dls", "--via", via, "--no-log"])
    _refused(r, "--via")


@pytest.mark.parametrize("args", [["tick", "SPEC", "--q", ""], ["tick", "SPEC", "--q", " , "],
                                  ["kinematics", "nao_h25", "--q", ""], ["kinematics", "panda_dual", "--q", ","]])
def test_empty_q_is_not_home(tmp_path, args):
    args = [str(_spec(tmp_path)) if a == "SPEC" else a for a in args]
    _refused(cli.invoke(app, args), "--q")


# --- crashes: the runner never dies on arithmetic ---------------------------------------------

def _crash_at(monkeypatch, controller: str, tick: int, exc: Exception):
    real = Scenario.control_step

    def control_step(self, name):
        step = real(self, name)
        if name != controller:
            return step
        calls = {"n": 0}

        def crashing(theta):
            calls["n"] += 1
            if calls["n"] > tick:
                raise exc
            return step(theta)
        return crashing
    monkeypatch.setattr(Scenario, "control_step", control_step)


@pytest.mark.parametrize("exc", [ZeroDivisionError("float division by zero"), OverflowError("(34, 'Result too large')"),
                                 RuntimeError("boom"), KeyError("x")])
def test_controller_crash_keeps_its_log_and_the_others_run(tmp_path, monkeypatch, exc):
    _crash_at(monkeypatch, "cf-dls", 4, exc)
    spec = _spec(tmp_path)
    r = cli.invoke(app, ["run", str(spec), "-c", "cf-dls,cf-sri", "--rrd", str(tmp_path / "r.rrd")])
    assert r.exit_code == 1, r.output
    assert "Traceback" not in r.output and "tick 4" in r.output and type(exc).__name__ in r.output
    crashed, other = read_recording(tmp_path / "r-cf-dls.rrd"), read_recording(tmp_path / "r-cf-sri.rrd")
    assert crashed.ticks == 4 and crashed.meta.incomplete
    assert "tick 4" in crashed.meta.incomplete_reason and type(exc).__name__ in crashed.meta.incomplete_reason
    assert other.ticks == 10 and not other.meta.incomplete
    shown = cli.invoke(app, ["inspect", str(tmp_path / "r-cf-dls.rrd")])
    assert shown.exit_code == 0 and "INCOMPLETE" in shown.output


def test_drive_turns_exceptions_into_a_stop_and_interrupts_into_run_interrupted(tmp_path):
    s = load_scenario(_spec(tmp_path))
    step = R.local_source(s.control_step("cf-dls"))

    def source(theta, k, fail=None):
        if k == 3:
            raise fail
        return step(theta, k)
    res = R.drive(s, "cf-dls", lambda th, k: source(th, k, OverflowError("big")), R.make_simulator(
        s.robot, s.spec.simulator))
    assert res.failed and "tick 3" in res.failed and "OverflowError" in res.failed and res.log.ticks == 3
    with pytest.raises(R.RunInterrupted) as info:
        R.drive(s, "cf-dls", lambda th, k: source(th, k, KeyboardInterrupt()), R.make_simulator(
            s.robot, s.spec.simulator))
    part = info.value.result
    assert isinstance(info.value, KeyboardInterrupt) and part.log.ticks == 3 and part.log.meta.incomplete
    back = read_recording(write_recording(part.log, tmp_path / "p.rrd"))
    assert back.meta.incomplete and "SIGINT" in back.meta.incomplete_reason and back.ticks == 3
    assert np.array_equal(back.q, part.log.q)


def test_atomic_path_leaves_nothing_behind(tmp_path):
    target = tmp_path / "f.rrd"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise KeyboardInterrupt
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["f.rrd"]


# --- SIGINT / SIGTERM during a real `cdtsqp run` ---------------------------------------------

@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_after_the_first_recording_keeps_it_and_a_partial_one(tmp_path, sig, code):
    """Two controllers: the first completes and is kept; the one running at the signal is
    written as a readable partial recording marked incomplete; no .part file is left."""
    data = yaml.safe_load((TASKS / "panda_box.yaml").read_text())
    data.update(name="box", duration=30.0, output=str(tmp_path / "out"))  # 6000 ticks per run
    data["controllers"] = {"first": {"type": "closed_form", "inversion": "dls", "lambda": 0.01},
                           "second": {"type": "closed_form", "inversion": "dls", "lambda": 0.01}}
    spec = tmp_path / "two.yaml"
    spec.write_text(yaml.safe_dump(data))
    out = tmp_path / "recs"
    exe = Path(sys.executable).with_name("cdtsqp")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cdtsqp.cli.main"]
    proc = subprocess.Popen([*cmd, "run", str(spec), "--rrd", str(out / "r.rrd")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 400
        while time.time() < deadline and proc.poll() is None and not (out / "r-first.rrd").exists():
            time.sleep(0.1)
        time.sleep(0.3)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    if proc.returncode == 0:
        pytest.skip("the second run finished before the signal (a very fast machine)")
    name = signal.Signals(sig).name
    assert proc.returncode == code, stdout[-600:]
    assert "Traceback" not in stderr and f"interrupted by {name}" in stderr, stderr
    first, second = read_recording(out / "r-first.rrd"), read_recording(out / "r-second.rrd")
    assert first.ticks == 6000 and not first.meta.incomplete
    assert 0 <= second.ticks < 6000 and second.meta.incomplete and name in second.meta.incomplete_reason
    assert any(e.level == "error" and "interrupted" in e.text for e in second.events)
    assert sorted(p.name for p in out.iterdir()) == ["r-first.rrd", "r-second.rrd"]  # no .part file
    shown = cli.invoke(app, ["inspect", str(out / "r-second.rrd")])
    assert shown.exit_code == 0 and "INCOMPLETE" in shown.output


@pytest.mark.parametrize("controller, position", [("cf-tsvd", [3.0, 2.0, 2.0]), ("qp-sri", [1e308, 0.0, 0.0])])
def test_far_and_huge_targets_never_crash_the_runner(tmp_path, controller, position):
    """The issue's reproductions: closed-form tsvd with K = 50 and a far target, a 1e308 target
    under qp-sri. Whatever the arithmetic does, the run ends cleanly with a readable recording."""
    data = yaml.safe_load((TASKS / "panda_box.yaml").read_text())
    for t in data["tasks"]:
        t["gain"] = 50.0
        if t["name"] == "box_pose":
            t["target"] = {"position": position, "rpy": [0.0, 0.0, 0.3]}
    data.update(name="far", duration=0.2, output=str(tmp_path / "out"))
    spec = tmp_path / "far.yaml"
    spec.write_text(yaml.safe_dump(data))
    r = cli.invoke(app, ["run", str(spec), "-c", controller, "--rrd", str(tmp_path / "r.rrd")])
    if r.exit_code == 2:  # refused up front (a workspace bound on targets): also a clean answer
        _refused(r)
        return
    assert r.exit_code in (0, 1) and "Traceback" not in r.output, r.output
    assert isinstance(r.exception, (type(None), SystemExit))
    assert read_recording(tmp_path / "r.rrd").ticks <= 40
