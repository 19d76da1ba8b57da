"""Recording round trip (.rrd written by the recorder, read back by Rerun's reader), geometry,
`cdtsqp inspect` and the bad-file errors."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import mujoco
import numpy as np
import pytest
import rerun as rr
from runlog_factory import make_log, make_meta
from typer.testing import CliRunner

from cdtsqp import dq
from cdtsqp.errors import RecordingError, RobotError
from cdtsqp.recording import layout as L
from cdtsqp.recording.reader import export_csv, read_recording, recording_info
from cdtsqp.recording.recorder import spawn_viewer, write_recording
from cdtsqp.run.runlog import RunLog
from cdtsqp.run.summary import summarize

NAO = Path(__file__).resolve().parents[1] / "robots" / "nao_h25.xml"

TOY_MJCF = """
<mujoco model="toy">
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="base" pos="0 0 0.1">
      <geom name="base_box" type="box" size="0.05 0.05 0.05" rgba="0.3 0.3 0.3 1"/>
      <body name="link1" pos="0 0 0.05">
        <joint name="j0" type="hinge" axis="0 1 0" range="-1 1"/>
        <geom name="l1" type="capsule" fromto="0 0 0  0.2 0 0.1" size="0.02"/>
        <body name="link2" pos="0.2 0 0.1" quat="0.9238795 0 0.3826834 0">
          <joint name="j1" type="hinge" axis="0 0 1" range="-1 1"/>
          <geom name="l2" type="capsule" fromto="0 0 0  0.15 0 0" size="0.015"/>
          <geom name="tip" type="sphere" pos="0.15 0 0" size="0.02"/>
        </body>
      </body>
      <body name="link3" pos="0 0.1 0.05">
        <joint name="j2" type="hinge" axis="1 0 0" range="-1 1"/>
        <geom name="l3" type="cylinder" fromto="0 0 0  0 0.1 0" size="0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _store(path: Path):
    return rr.chunk.RrdReader(path).stream().collect()


def _static(store, entity: str, column: str):
    for c in store.stream().to_chunks():
        if c.entity_path == entity and c.is_static:
            b = c.to_record_batch()
            if column in b.schema.names:
                return b.column(column).to_pylist()[0]
    raise KeyError(f"{entity}:{column}")


def _temporal(store, entity: str, column: str) -> np.ndarray:
    """(T, …) array of a per-tick component, rows in tick order."""
    tbl = store.reader(index=L.TICK, contents=entity).to_arrow_table().sort_by(L.TICK)
    return np.array(tbl[f"{entity}:{column}"].to_pylist(), dtype=float)[:, 0]


def _assert_same_log(a: RunLog, b: RunLog) -> None:
    assert a.ticks == b.ticks
    for name in RunLog._ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype or name == "status", name
        np.testing.assert_array_equal(x, y, err_msg=name)  # exact; NaN == NaN here
    assert a.status_names == b.status_names
    assert a.events == b.events
    assert a.meta.to_dict() == b.meta.to_dict()


def test_round_trip_reproduces_log_and_summary_exactly(tmp_path):
    log = make_log(T=400)
    path = write_recording(log, tmp_path / "logs" / "run.rrd")
    assert path.is_file() and not (tmp_path / "logs" / "run.rrd.part").exists()
    back = read_recording(path)
    _assert_same_log(log, back)
    assert summarize(back) == summarize(log)
    assert [e.text for e in back.events][:2] == ["j0 reached its upper stop",
                                                 "second event at the same tick"]
    reader = rr.chunk.RrdReader(path)
    assert reader.blueprints(), "the default blueprint is stored with the file"
    doc = json.loads(_static(_store(path), L.META, "TextDocument:text")[0])
    assert doc["format"] == L.FORMAT_NAME and doc["ticks"] == 400


def test_empty_log_round_trips(tmp_path):
    log = RunLog(make_meta(), 5)
    log.event(0, "error", "spec rejected before the first tick")
    back = read_recording(write_recording(log, tmp_path / "empty.rrd"))
    _assert_same_log(log, back)
    assert summarize(back) == summarize(log)


def test_relative_arrow_lands_on_hand_1_and_frames_match_poses(tmp_path):
    log = make_log(T=60)
    store = _store(write_recording(log, tmp_path / "r.rrd"))
    origins = _temporal(store, L.X_R, "Arrows3D:origins")
    vectors = _temporal(store, L.X_R, "Arrows3D:vectors")
    p1 = np.array([dq.translation(x) for x in log.x1])
    p2 = np.array([dq.translation(x) for x in log.x2])
    np.testing.assert_allclose(origins, p2, atol=1e-6)  # float32 storage
    np.testing.assert_allclose(origins + vectors, p1, atol=1e-6)
    hand = _temporal(store, L.HANDS[0], "Transform3D:translation")
    np.testing.assert_allclose(hand, p1, atol=1e-6)
    target = _static(store, f"{L.TARGETS}/absolute_pose/0_absolute_pose", "Transform3D:translation")
    np.testing.assert_allclose(target[0], [0.2, 0.0, 0.1], atol=1e-7)


def test_geometry_from_mjcf_follows_the_logged_joints(tmp_path):
    model_path = tmp_path / "toy.xml"
    model_path.write_text(TOY_MJCF)
    meta = make_meta(n=3, k=1, model_path=str(model_path))
    log = make_log(T=30, meta=meta)
    store = _store(write_recording(log, tmp_path / "toy.rrd"))
    entities = {c.entity_path for c in store.stream().to_chunks()}
    for body in ("base", "link1", "link2", "link3", "world"):
        assert f"{L.ROBOT}/{body}" in entities
    model = mujoco.MjModel.from_xml_path(str(model_path))
    data = mujoco.MjData(model)
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "l2")
    anchor = np.array(_static(store, f"{L.ROBOT}/link2/l2_{g}", "Capsules3D:translations")[0])
    body_p = _temporal(store, f"{L.ROBOT}/link2", "Transform3D:translation")
    body_q = _temporal(store, f"{L.ROBOT}/link2", "Transform3D:quaternion")  # xyzw
    for i in (0, 17, 29):
        data.qpos[:] = log.q[i]  # the toy's qpos order is j0, j1, j2
        mujoco.mj_kinematics(model, data)
        start = data.geom_xpos[g] - data.geom_xmat[g].reshape(3, 3)[:, 2] * model.geom_size[g][1]
        r = np.concatenate([body_q[i][3:], body_q[i][:3]])  # -> wxyz
        drawn = body_p[i] + dq.quat_to_matrix(r) @ anchor
        np.testing.assert_allclose(drawn, start, atol=1e-6)
    base = _static(store, f"{L.ROBOT}/base", "Transform3D:translation")  # never moves: static
    np.testing.assert_allclose(base[0], [0, 0, 0.1], atol=1e-7)


def test_bad_model_is_a_robot_error_and_leaves_no_file(tmp_path):
    log = make_log(T=5, meta=make_meta(n=4, k=1, model_path=str(tmp_path / "none.xml")))
    with pytest.raises(RobotError, match="none.xml"):
        write_recording(log, tmp_path / "a.rrd")
    (tmp_path / "toy.xml").write_text(TOY_MJCF)
    with pytest.raises(RobotError, match="j3"):  # the toy has j0..j2, the log 4 joints
        write_recording(log, tmp_path / "a.rrd", model_path=tmp_path / "toy.xml")
    assert not list(tmp_path.glob("*.rrd*"))


@pytest.mark.skipif(not NAO.is_file(), reason="robots/nao_h25.xml not in the repo yet")
def test_nao_model_geometry_and_round_trip(tmp_path):
    model = mujoco.MjModel.from_xml_path(str(NAO))
    joints = tuple(model.joint(j).name for j in range(model.njnt) if model.jnt_type[j] == 3)
    meta = make_meta(n=len(joints), k=4, model_path=str(NAO), joint_names=joints,
                     q_min=np.full(len(joints), -2.1), q_max=np.full(len(joints), 2.1))
    log = make_log(T=100, meta=meta)
    path = write_recording(log, tmp_path / "nao.rrd")
    info = recording_info(path)
    bodies = {e for e in info.entities if e.count("/") == 3 and e.startswith(L.ROBOT)}
    assert {f"{L.ROBOT}/l_wrist", f"{L.ROBOT}/r_wrist", f"{L.ROBOT}/torso"} <= bodies
    back = read_recording(path)
    _assert_same_log(log, back)
    assert summarize(back) == summarize(log)


def test_recording_info_and_csv_export(tmp_path):
    log = make_log(T=40)
    path = write_recording(log, tmp_path / "run.rrd")
    info = recording_info(path)
    assert L.META in info.entities and L.plot_q("j0") in info.entities
    assert info.timelines["tick"] == (0.0, 39.0)
    assert info.timelines["sim_time"][1] == pytest.approx(39 * 0.005)
    files = export_csv(read_recording(path), tmp_path / "csv")
    assert [f.name for f in files] == ["joints.csv", "tasks.csv", "controller.csv", "poses.csv"]
    rows = {f.name: list(csv.reader(f.open())) for f in files}
    head = rows["joints.csv"][0]
    assert head[:4] == ["tick", "t [s]", "q_j0 [rad]", "q_j1 [rad]"] and "qdot_j3 [rad/s]" in head
    assert rows["tasks.csv"][0] == ["tick", "t [s]", "err_absolute pose [1]", "err_rel/translation [m]"]
    assert "sigma_min [1]" in rows["controller.csv"][0] and len(rows["poses.csv"][0]) == 2 + 32
    assert all(len(r) == 41 for r in rows.values())  # header + 40 ticks
    q_col = np.array([float(r[2]) for r in rows["joints.csv"][1:]])
    np.testing.assert_array_equal(q_col, log.q[:, 0])  # decimal repr round-trips exactly
    status = [r[rows["controller.csv"][0].index("status")] for r in rows["controller.csv"][1:]]
    assert status.count("ok") == 40  # the failure is at tick 200, beyond this short log


def _invoke(args: list[str]):
    from cdtsqp.cli.main import app
    single = len(app.registered_commands) == 1 and not app.registered_groups \
        and app.registered_callback is None  # Typer then runs the command without its name
    return CliRunner().invoke(app, args if single else ["inspect", *args])


def test_inspect_two_files_side_by_side_json_and_csv(tmp_path):
    a = write_recording(make_log(T=300), tmp_path / "A.rrd")
    b = write_recording(make_log(T=20, seed=1), tmp_path / "B.rrd")
    res = _invoke([str(a), str(b)])
    assert res.exit_code == 0, res.output
    assert "A.rrd" in res.stdout and "B.rrd" in res.stdout
    assert "converged in" in res.stdout and "did not converge" in res.stdout
    res = _invoke([str(a), str(b), "--json", "--csv", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert [r["summary"]["ticks"] for r in doc["recordings"]] == [300, 20]
    assert doc["recordings"][0]["summary"] == json.loads(json.dumps(
        summarize(read_recording(a)).to_dict()))
    assert (tmp_path / "out" / "A" / "joints.csv").is_file()
    assert (tmp_path / "out" / "B" / "poses.csv").is_file()


@pytest.fixture
def bad_files(tmp_path) -> dict[str, Path]:
    good = write_recording(make_log(T=200), tmp_path / "good.rrd").read_bytes()
    (tmp_path / "truncated.rrd").write_bytes(good[: len(good) // 2])
    (tmp_path / "corrupt.rrd").write_bytes(np.random.default_rng(0).bytes(4096))
    rec = rr.RecordingStream("someone_else", recording_id="plain")
    rec.save(tmp_path / "plain.rrd")
    rec.send_columns("/x", indexes=[rr.TimeColumn("tick", sequence=np.arange(5))],
                     columns=rr.Scalars.columns(scalars=np.arange(5.0)))
    rec.flush()
    rec.disconnect()
    return {"missing": tmp_path / "missing.rrd", "truncated": tmp_path / "truncated.rrd",
            "corrupt": tmp_path / "corrupt.rrd", "not cdtsqp": tmp_path / "plain.rrd"}


@pytest.mark.parametrize("kind, words", [("missing", "no such file"), ("truncated", "truncated"),
                                         ("corrupt", "not an RRD"), ("not cdtsqp", "cdtsqp")])
def test_bad_files_raise_recording_error_and_exit_2(bad_files, kind, words):
    path = bad_files[kind]
    with pytest.raises(RecordingError) as e:
        read_recording(path)
    assert str(path) in str(e.value) and words in str(e.value)
    res = _invoke([str(path)])
    assert res.exit_code == 2
    assert path.name in res.stderr and "Traceback" not in res.output


def test_spawn_viewer_without_display_says_how_to_open(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    msg = spawn_viewer(tmp_path / "run.rrd")
    assert f"rerun {(tmp_path / 'run.rrd').resolve()}" in msg and os.environ.get("DISPLAY") is None
