"""Whole runs under MuJoCo: same pose as the kinematic simulator, mechanical stops in the
recording, `run --json` = `inspect --json`, `--spawn` without a display, offscreen frames."""

from __future__ import annotations

import ctypes.util
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp import dq
from cdtsqp.cdts.space import cdts
from cdtsqp.recording.reader import read_recording
from cdtsqp.recording.recorder import display_rows, write_recording
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.run.runner import run
from cdtsqp.run.summary import summarize
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.sim import make_simulator, parse_sim_config

TASKS = Path(__file__).resolve().parents[1] / "tasks"
runner = CliRunner()
ONE8 = np.eye(8)[0]  # the unit dual quaternion
ONE4 = np.eye(4)[0]


def _pose_error(a: np.ndarray, b: np.ndarray) -> float:
    """‖1 − a* b‖ (the spec's invariant pose error), on the short way round (b or −b)."""
    return min(float(np.linalg.norm(ONE8 - dq.mul(dq.conj(a), s * b))) for s in (1.0, -1.0))


def _rotation_error(a: np.ndarray, b: np.ndarray) -> float:
    return min(float(np.linalg.norm(ONE4 - dq.qmul(dq.qconj(a), s * b))) for s in (1.0, -1.0))


@pytest.fixture(scope="module")
def tray():
    return load_scenario(TASKS / "nao_tray.yaml")


@pytest.mark.parametrize("controller", ["qp-sri", "cf-sri"])
def test_kinematic_and_mujoco_converge_to_the_same_pose(tray, controller):
    # The spec's own 10 s: K = 0.4 1/s leaves 2 % of the initial error, and both simulators get
    # every task under its tolerance within it (kinematic at 8.9 s, MuJoCo at 9.3 s: the servos
    # lag and gravity sags the arms a little, which the closed loop corrects).
    final = {}
    for sim in ("kinematic", "mujoco"):
        res = run(tray, controller, make_simulator(tray.robot, parse_sim_config({"type": sim})))
        assert res.stopped is None and res.log.ticks == tray.ticks
        assert res.summary.converged, f"{sim}: {res.summary.verdict}"
        assert res.summary.simulator == sim
        final[sim] = res.log
    k, m = final["kinematic"], final["mujoco"]
    tol = {t.name: t.tolerance for t in tray.tasks}
    # Final poses agree within the spec's own task tolerances (each in its task's unit).
    assert _pose_error(k.x_a[-1], m.x_a[-1]) <= tol["tray_pose"]
    d2 = [float(np.sum(dq.translation(x[-1]) ** 2)) for x in (k.x_r, m.x_r)]  # [m²]
    assert abs(d2[0] - d2[1]) <= tol["hands_apart"]
    assert _rotation_error(k.x_r[-1][:4], m.x_r[-1][:4]) <= tol["mirrored"]
    # MuJoCo's Θ is measured, not the integrated command: the two runs differ, a little.
    assert 0 < np.abs(k.q[-1] - m.q[-1]).max() < 0.01


# ------------------------------------------------------------------ mechanical stops


def test_stops_spec_targets_lie_beyond_the_elbow_stops():
    """tasks/nao_tray_stops.yaml: its targets are the CDTS of a pose with hyperextended elbows."""
    s = load_scenario(TASKS / "nao_tray_stops.yaml")
    r = s.robot
    star = np.array([0.6, 0.271535, -np.pi / 2, 0.065, 0.0, 0.6, -0.271535, np.pi / 2, -0.065, 0.0])
    outside = [j for j, q in zip(r.joint_names, star) if not r.q_min[r.joint_names.index(j)] <= q
               <= r.q_max[r.joint_names.index(j)]]
    assert outside == ["LElbowRoll", "RElbowRoll"]  # 0.1 rad past the straight stops
    c = cdts(arm_poses(r, star))
    targets = {t.name: t.target for t in s.tasks}
    assert _pose_error(targets["tray_pose"], c.x_a) < 1e-5
    assert abs(targets["hands_apart"][0] - np.sum(dq.translation(c.x_r) ** 2)) < 1e-5
    assert _rotation_error(targets["mirrored"], c.x_r[:4]) < 1e-5


@pytest.fixture(scope="module")
def stop_runs(tmp_path_factory):
    """Both controllers of the stops spec under MuJoCo, written and read back."""
    s = load_scenario(TASKS / "nao_tray_stops.yaml")
    assert s.spec.simulator.type == "mujoco"
    out = tmp_path_factory.mktemp("stops")
    runs = {}
    for controller in ("cf-sri", "qp-sri"):
        res = run(s, controller)
        runs[controller] = (res, read_recording(write_recording(res.log, out / f"{controller}.rrd")))
    return s, runs


def test_closed_form_drives_the_elbows_into_their_stops(stop_runs):
    s, runs = stop_runs
    res, back = runs["cf-sri"]
    r, J = s.robot, s.robot.joint_names
    summary = summarize(back)  # from the recording alone
    assert summary == res.summary
    hit = {j for j, n in summary.stop_events.items() if n}
    assert hit == {"LElbowRoll", "RElbowRoll"}
    stops = [e for e in back.events if e.text.startswith("mechanical stop")]
    assert stops and stops[0].level == "warn" and "LElbowRoll" in stops[0].text
    t0 = stops[0].tick
    assert back.at_stop[t0, J.index("LElbowRoll")] and not back.at_stop[t0 - 1].any()
    for name, bound in (("LElbowRoll", r.q_max), ("RElbowRoll", r.q_min)):
        j = J.index(name)
        assert back.at_stop[-1, j]  # still pressed at the end: the closed form keeps pushing
        assert np.abs(back.q[t0:, j] - bound[j]).max() < s.spec.simulator.stop_tol  # really at the stop
        outward = np.sign(bound[j] - 0.5 * (r.q_min[j] + r.q_max[j]))
        assert np.all(back.qdot[t0:, j] * outward > 0)  # the command points into the stop
    assert not summary.converged


def test_qp_reaches_the_same_limits_without_a_stop(stop_runs):
    s, runs = stop_runs
    res, back = runs["qp-sri"]
    summary = summarize(back)
    assert summary == res.summary
    assert summary.stop_events_total == 0 and not back.at_stop.any()
    assert not [e for e in back.events if "stop" in e.text]
    J, r = s.robot.joint_names, s.robot
    for name, bound in (("LElbowRoll", r.q_max), ("RElbowRoll", r.q_min)):
        j = J.index(name)
        assert abs(back.q[-1, j] - bound[j]) < 1e-3  # at its limit: the target lies beyond it
        assert np.abs(back.q[:, j] - np.clip(back.q[:, j], r.q_min[j], r.q_max[j])).max() < 1e-4
    cf = runs["cf-sri"][0].summary
    worst = lambda sm: max(t.final_error / t.tolerance for t in sm.tasks)  # noqa: E731
    assert not summary.converged and worst(summary) < worst(cf)  # out of reach, but closer


def test_robot_is_redrawn_where_the_joints_moved(stop_runs):
    back = stop_runs[1]["cf-sri"][1]
    rows = display_rows(back.q)
    assert rows[0] == 0 and rows[-1] == back.ticks - 1 and len(rows) < back.ticks
    travel = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(back.q, axis=0)).max(axis=1))])
    step = np.abs(np.diff(back.q, axis=0)).max()
    assert np.diff(travel[rows]).max() <= 1e-3 + step  # no joint moved more between two redraws


# ------------------------------------------------------------------ the CLI


def _spec(tmp_path: Path, name: str = "nao_tray.yaml", **changes) -> Path:
    data = yaml.safe_load((TASKS / name).read_text())
    data.update(output=str(tmp_path / "logs"), **changes)
    p = tmp_path / f"spec-{len(list(tmp_path.glob('spec-*')))}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _close(a, b, path: str = "") -> None:
    """Equal JSON documents; floats to float32 precision (rtol 2^-23)."""
    if isinstance(a, float) and isinstance(b, float):
        assert b == pytest.approx(a, rel=2.0 ** -23, abs=1e-300), path
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{path}[{i}]")
    else:
        assert a == b, path


def test_run_json_summary_equals_inspect_json_summary(tmp_path):
    spec = _spec(tmp_path, duration=2.0)  # 400 ticks under MuJoCo, the QP with its solver status
    rrd = tmp_path / "out" / "run.rrd"
    r = runner.invoke(app, ["run", str(spec), "--sim", "mujoco", "-c", "qp-sri", "--json", "--rrd", str(rrd)])
    assert r.exit_code == 0, r.output
    ran = json.loads(r.stdout)["runs"][0]
    assert ran["recording"] == str(rrd) and ran["summary"]["simulator"] == "mujoco"
    i = runner.invoke(app, ["inspect", str(rrd), "--json"])
    assert i.exit_code == 0, i.output
    back = json.loads(i.stdout)["recordings"][0]
    _close(ran["summary"], back["summary"])
    # Every number the summary is computed from is stored as float64: the match is exact.
    assert ran["summary"] == back["summary"]
    assert back["info"]["timelines"]["tick"] == [0.0, 399.0]
    assert back["info"]["timelines"]["sim_time"][1] == pytest.approx(399 * 0.005)


def test_spawn_without_display_says_where_the_file_is(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd = tmp_path / "s.rrd"
    r = runner.invoke(app, ["run", str(_spec(tmp_path, duration=0.05)), "-c", "cf-sri",
                            "--rrd", str(rrd), "--spawn"])
    assert r.exit_code == 0, r.output
    assert rrd.is_file()
    said = " ".join(r.stderr.split())  # Rich wraps long lines
    assert "no display" in said and f"open it with `rerun {rrd.resolve()}`" in said


def _render_spec(tmp_path: Path) -> Path:
    return _spec(tmp_path, duration=0.25, simulator={
        "type": "mujoco", "render": {"width": 64, "height": 48, "every": 20}})


@pytest.mark.skipif(not (ctypes.util.find_library("EGL") or ctypes.util.find_library("OSMesa")),
                    reason="no OpenGL backend for offscreen rendering (libEGL or libOSMesa) here")
def test_run_renders_png_frames(tmp_path):
    from PIL import Image

    rrd = tmp_path / "r.rrd"
    r = runner.invoke(app, ["run", str(_render_spec(tmp_path)), "-c", "cf-sri", "--rrd", str(rrd)])
    assert r.exit_code == 0, r.output
    frames = sorted((tmp_path / "r-frames").glob("*.png"))
    assert "frames not rendered" not in r.output, r.output
    assert len(frames) == 3  # ticks 0, 20, 40 of 50
    with Image.open(frames[0]) as im:
        assert im.size == (64, 48) and np.asarray(im).std() > 0  # not a blank image
    assert rrd.is_file()


@pytest.mark.skipif(bool(ctypes.util.find_library("OSMesa")), reason="OSMesa is installed here, so "
                    "forcing it does not make a backend missing")
def test_missing_gl_backend_is_a_warning_not_a_crash(tmp_path, monkeypatch):
    from cdtsqp.sim import render

    monkeypatch.setattr(render, "default_backends", lambda: ("osmesa",))  # libOSMesa is absent
    rrd = tmp_path / "m.rrd"
    r = runner.invoke(app, ["run", str(_render_spec(tmp_path)), "-c", "cf-sri", "--rrd", str(rrd)])
    assert r.exit_code == 0, r.output
    assert "frames not rendered" in r.output and "apt-get install" in r.output
    assert "Traceback" not in r.output and rrd.is_file() and "recording:" in r.output
    assert not list((tmp_path / "m-frames").glob("*.png"))
