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
