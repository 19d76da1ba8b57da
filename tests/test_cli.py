"""The CLI: robots, kinematics (JSON keys, batches, bad --q), run (summary, recording), tick."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp import dq
from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.recording.reader import read_recording
from cdtsqp.robot.model import load_robot
from cdtsqp.run.summary import summarize

TASKS = Path(__file__).resolve().parents[1] / "tasks"
runner = CliRunner()


def test_robots_lists_both_shipped_robots():
    r = runner.invoke(app, ["robots", "--json"])
    assert r.exit_code == 0, r.output
    rows = {row["name"]: row for row in json.loads(r.output)}
    assert rows["nao_h25"]["dof"] == 10 and rows["panda_dual"]["dof"] == 14
    assert [a["end_effector"] for a in rows["nao_h25"]["arms"]] == ["l_hand", "r_hand"]
    assert runner.invoke(app, ["robots"]).exit_code == 0


def test_kinematics_json_has_documented_keys_and_consistent_values():
    robot = load_robot("nao_h25")
    q = np.linspace(-0.3, 0.3, 10).clip(robot.q_min, robot.q_max)
    r = runner.invoke(app, ["kinematics", "nao_h25", "--q", ",".join(map(str, q)), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert {"x1", "x2", "x_r", "x_a", "J1", "J2", "J_r", "J_a", *PRIMITIVES} <= set(doc)
    x1, x2, x_r = (np.array(doc[k]) for k in ("x1", "x2", "x_r"))
    assert x1.shape == (8,) and np.array(doc["J_a"]).shape == (8, 10)
    xr = dq.mul(dq.conj(x2), x1)
    assert np.allclose(x_r, xr) or np.allclose(x_r, -xr)
    assert np.allclose(doc["relative_distance"]["value"], [np.sum(dq.translation(x_r) ** 2)])


def test_kinematics_q_file_gives_a_list(tmp_path):
    robot = load_robot("panda_dual")
    f = tmp_path / "qs.txt"
    f.write_text("# two configurations\n" + "\n".join(",".join(map(str, robot.q_home + d)) for d in (0.0, 0.01)) + "\n")
    r = runner.invoke(app, ["kinematics", "panda_dual", "--q-file", str(f), "--json"])
    assert r.exit_code == 0, r.output
    docs = json.loads(r.output)
    assert len(docs) == 2 and np.allclose(docs[1]["q"], robot.q_home + 0.01)


@pytest.mark.parametrize("q, why", [("0,0,0", "10"), ("0,0,0,0,0,0,0,0,0,nan", "finite"),
                                    ("0,0,0,0,0,0,0,0,0,inf", "finite"), ("a,b", "numbers")])
def test_bad_q_is_a_clear_error(q, why):
    r = runner.invoke(app, ["kinematics", "nao_h25", "--q", q])
    assert r.exit_code == 2
    assert "--q" in r.output and why in r.output and "Traceback" not in r.output


def test_bad_q_file_line_is_named(tmp_path):
    f = tmp_path / "qs.txt"
    f.write_text(",".join(["0.1"] * 10) + "\n" + ",".join(["0.1"] * 9) + "\n")
    r = runner.invoke(app, ["kinematics", "nao_h25", "--q-file", str(f)])
    assert r.exit_code == 2 and "line 2" in r.output


def test_unknown_robot_is_a_clear_error(tmp_path):
    r = runner.invoke(app, ["kinematics", "nao_h26"])
    assert r.exit_code == 2 and "nao_h26" in r.output and "Traceback" not in r.output


def short_spec(tmp_path, **changes):
    data = yaml.safe_load((TASKS / "nao_tray.yaml").read_text())
    data.update(duration=0.5, output=str(tmp_path / "logs"), **changes)
    p = tmp_path / "short.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_run_json_summary_and_recording_round_trip(tmp_path):
    spec = short_spec(tmp_path)
    r = runner.invoke(app, ["run", str(spec), "-c", "cf-sri", "-c", "qp-sri", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert [run["controller"] for run in doc["runs"]] == ["cf-sri", "qp-sri"]
    for run in doc["runs"]:
        s = run["summary"]
        assert s["ticks"] == 100 and not run["stopped"]
        rec = Path(run["recording"])
        assert rec.is_file() and rec.parent == tmp_path / "logs" and rec.name.startswith(f"nao_tray-{run['controller']}-")
        assert summarize(read_recording(rec)).to_dict() == s  # the recording alone gives the same summary
    r2 = runner.invoke(app, ["run", str(spec), "-c", "cf-dls", "--no-log"])
    assert r2.exit_code == 0 and "cf-dls" in r2.output and "recording:" not in r2.output


def test_run_unknown_controller_is_exit_2(tmp_path):
    r = runner.invoke(app, ["run", str(short_spec(tmp_path)), "-c", "cf-magic", "--no-log"])
    assert r.exit_code == 2 and "cf-magic" in r.output and "cf-sri" in r.output


def test_tick_reports_errors_singular_values_and_qdot(tmp_path):
    r = runner.invoke(app, ["tick", str(TASKS / "nao_tray.yaml"), "-c", "cf-sri", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert [t["name"] for t in doc["tasks"]] == ["tray_pose", "hands_apart", "mirrored"]
    assert len(doc["qdot"]) == 10 and doc["levels"][0]["intrinsic_rank"] == 10
    assert len(doc["levels"][0]["singular_values"]) == 10
    assert doc["damping"] >= 0 and doc["status"] == "ok"
    bad = runner.invoke(app, ["tick", str(TASKS / "nao_tray.yaml"), "--q", "1,2,3"])
    assert bad.exit_code == 2


# --- start-up, --version, shipped specs by name, consistent options, 80-column tables ------------

import subprocess  # noqa: E402
import sys  # noqa: E402

from cdtsqp.cli.common import controller_names  # noqa: E402
from cdtsqp.data import TASKS_DIR, find_spec, shipped_specs  # noqa: E402
from cdtsqp.errors import SpecError  # noqa: E402

HEAVY = ("numpy", "scipy", "pinocchio", "mujoco", "numba", "rerun", "matplotlib", "zmq")


def _modules_after(argv: list[str]) -> set[str]:
    """The heavy top-level modules imported by `cdtsqp ARGV` in a fresh interpreter."""
    code = ("import sys\nfrom cdtsqp.cli.main import app\n"
            f"try:\n    app({argv!r})\nexcept SystemExit:\n    pass\n"
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    return set(eval(p.stderr.strip().splitlines()[-1]))


def test_help_and_version_import_none_of_the_heavy_modules():
    assert _modules_after(["--help"]) == set()
    assert _modules_after(["--version"]) == set()
    assert _modules_after(["run", "--help"]) == set()


def test_validate_imports_no_rerun_matplotlib_or_zmq():
    loaded = _modules_after(["validate", str(TASKS / "nao_tray.yaml")])
    assert "pinocchio" in loaded  # it does load the robot
    assert not loaded & {"rerun", "matplotlib", "zmq"}


def test_version_prints_the_package_version():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and r.output.startswith("cdtsqp ") and r.output.split()[1][0].isdigit()


def test_find_spec_resolves_files_and_shipped_names(tmp_path):
    assert find_spec("nao_tray") == TASKS_DIR / "nao_tray.yaml"
    assert find_spec("nao_tray.yaml") == TASKS_DIR / "nao_tray.yaml"
    assert find_spec("paper/fig2_dls_vs_sri") == TASKS_DIR / "paper" / "fig2_dls_vs_sri.yaml"
    own = short_spec(tmp_path)
    assert find_spec(own) == own and find_spec(str(own)) == own
    assert {"nao_tray", "panda_box", "paper/fig2_dls_vs_sri"} <= set(shipped_specs())
    with pytest.raises(SpecError, match="shipped spec name .*nao_tray"):
        find_spec("nao_tary")


def test_commands_take_a_shipped_spec_by_name():
    r = runner.invoke(app, ["validate", "paper/fig2_dls_vs_sri"])
    assert r.exit_code == 0 and "valid" in r.output, r.output
    r = runner.invoke(app, ["tick", "nao_tray", "-c", "cf-sri", "--json"])
    assert r.exit_code == 0 and json.loads(r.output)["controller"] == "cf-sri"
    bad = runner.invoke(app, ["validate", "nao_tary"])
    assert bad.exit_code == 2 and "nao_tray" in bad.output and "Traceback" not in bad.output


def test_controller_names_accept_repeats_and_commas():
    assert controller_names(None) is None and controller_names([]) is None
    assert controller_names(["cf-sri"]) == ["cf-sri"]
    assert controller_names(["cf-sri,cf-dls", "qp-sri"]) == ["cf-sri", "cf-dls", "qp-sri"]


def test_run_takes_comma_controllers_and_an_out_folder(tmp_path):
    spec = short_spec(tmp_path)
    r = runner.invoke(app, ["run", str(spec), "-c", "cf-sri,cf-dls", "--out", str(tmp_path / "recs"), "--json"])
    assert r.exit_code == 0, r.output
    runs = json.loads(r.stdout)["runs"]
    assert [x["controller"] for x in runs] == ["cf-sri", "cf-dls"]
    assert all(Path(x["recording"]).parent == tmp_path / "recs" for x in runs)
    both = runner.invoke(app, ["run", str(spec), "--out", str(tmp_path), "--rrd", str(tmp_path / "a.rrd")])
    assert both.exit_code == 2 and "--rrd" in both.output


def test_tick_takes_several_controllers():
    r = runner.invoke(app, ["tick", str(TASKS / "nao_tray.yaml"), "-c", "cf-sri", "-c", "cf-dls", "--json"])
    assert r.exit_code == 0, r.output
    assert [d["controller"] for d in json.loads(r.output)] == ["cf-sri", "cf-dls"]


def test_compare_takes_repeated_and_comma_controllers(tmp_path):
    spec = short_spec(tmp_path)  # the comma form, mixed in: test_controller_names_accept_repeats_and_commas
    r = runner.invoke(app, ["compare", str(spec), "-c", "cf-sri", "-c", "cf-dls", "--out", str(tmp_path / "cmp")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "cmp" / "metrics.json").read_text())
    assert {"cf-sri", "cf-dls"} <= set(json.dumps(doc).replace('"', " ").split())


def test_serve_defaults_match_the_library():
    from cdtsqp.cli import serve_cmd
    from cdtsqp.service.protocol import MAX_FRAME
    from cdtsqp.service.server import DEFAULT_BIND

    assert (serve_cmd.DEFAULT_BIND, serve_cmd.MAX_FRAME) == (DEFAULT_BIND, MAX_FRAME)


def _fits(output: str, width: int = 80) -> None:
    from rich.cells import cell_len  # terminal cells: the dot of q̇ is a combining character

    long = [line for line in output.splitlines() if cell_len(line) > width]
    assert not long, "\n".join(long)


def test_tables_fit_80_columns(tmp_path):
    narrow = CliRunner(env={"COLUMNS": "80"})
    r = narrow.invoke(app, ["robots"])
    assert r.exit_code == 0 and "panda_dual" in r.output
    _fits(r.output)
    r = narrow.invoke(app, ["run", str(TASKS / "nao_tray.yaml"), "-c", "cf-sri", "--no-log"])
    assert r.exit_code == 0 and "min σ_min" in r.output, r.output
    _fits(r.output)
    spec = short_spec(tmp_path)
    r = runner.invoke(app, ["run", str(spec), "-c", "cf-sri", "-c", "qp-sri", "--json"])
    recs = [run["recording"] for run in json.loads(r.stdout)["runs"]]
    r = narrow.invoke(app, ["inspect", *recs, "--out", str(tmp_path / "csv")])
    assert r.exit_code == 0 and "run summary" in r.output, r.output
    _fits(r.output.split("CSV of")[0])  # the CSV file list is paths, printed whole
    assert (tmp_path / "csv").is_dir()
    wide = runner.invoke(app, ["inspect", *recs, "--wide"])
    assert wide.exit_code == 0 and max(map(len, wide.output.splitlines())) > 80
