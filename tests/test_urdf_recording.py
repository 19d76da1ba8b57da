"""Recordings of URDF robots drawn from Pinocchio's visual model (no MuJoCo): meshes found through
package://, primitives, and bones when the meshes are missing (cdtsqp/recording/pin_scene.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import rerun as rr
from runlog_factory import make_log, make_meta
from urdfgen import dual_arm_urdf, write_package

from cdtsqp.errors import RobotError
from cdtsqp.recording import layout as L
from cdtsqp.recording.reader import read_recording
from cdtsqp.recording.recorder import display_rows, write_recording
from cdtsqp.robot.model import set_theta

JOINTS = ("a1", "a2", "a3", "b1", "b2", "b3")


def _store(path: Path):
    return rr.chunk.RrdReader(path).stream().collect()


def _temporal(store, entity: str, column: str) -> np.ndarray:
    """(T, …) array of a per-tick component, rows in tick order."""
    tbl = store.reader(index=L.TICK, contents=entity).to_arrow_table().sort_by(L.TICK)
    return np.array(tbl[f"{entity}:{column}"].to_pylist(), dtype=float)[:, 0]


def _log(urdf: Path, T: int = 20):
    return make_log(T=T, meta=make_meta(n=6, k=1, model_path=str(urdf), joint_names=JOINTS))


def test_urdf_meshes_through_package_uris_follow_the_logged_joints(tmp_path):
    urdf = write_package(tmp_path, kinds1=("revolute", "continuous", "revolute"))
    log = _log(urdf)
    path = write_recording(log, tmp_path / "duo.rrd")
    store = _store(path)
    entities = {c.entity_path for c in store.stream().to_chunks()}
    meshes = [e for e in entities if e.startswith(f"{L.ROBOT}/a_link")]
    assert len(meshes) == 3 and f"{L.ROBOT}/root_0" in entities  # three arm meshes; the root's box
    # the drawn pose of arm a's third link is Pinocchio's placement of that link's visual
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    ent = f"{L.ROBOT}/a_link3_0"
    p = _temporal(store, ent, "Transform3D:translation")
    r = _temporal(store, ent, "Transform3D:quaternion")  # x, y, z, w
    jids = [model.getJointId(j) for j in JOINTS]
    q_idx = np.array([model.idx_qs[j] for j in jids])
    cont = np.array([model.nqs[j] == 2 for j in jids])
    rows = display_rows(log.q)
    assert len(p) == len(rows) > 2
    for i in (0, len(rows) // 2, len(rows) - 1):
        pin.forwardKinematics(model, data, set_theta(pin.neutral(model), q_idx, cont, log.q[rows[i]]))
        M = data.oMi[model.getJointId("a3")]
        np.testing.assert_allclose(p[i], M.translation, atol=1e-6)
        np.testing.assert_allclose(
                                   pin.Quaternion(r[i][3], *r[i][:3]).matrix(), M.rotation, atol=1e-6)
    back = read_recording(path)
    np.testing.assert_array_equal(back.q, log.q)


def test_missing_meshes_are_drawn_as_bones(tmp_path):
    urdf = tmp_path / "duo.urdf"
    urdf.write_text(dual_arm_urdf(mesh="package://nowhere/meshes/tet.stl"))
    store = _store(write_recording(_log(urdf), tmp_path / "duo.rrd"))
    bones = {c.entity_path for c in store.stream().to_chunks() if "/bone_" in c.entity_path}
    assert len(bones) >= 6 and any("bone_a3" in b for b in bones)


def test_a_urdf_without_the_logged_joints_is_a_robot_error(tmp_path):
    urdf = tmp_path / "duo.urdf"
    urdf.write_text(dual_arm_urdf(kinds1=("revolute",) * 2))
    with pytest.raises(RobotError, match="a3"):
        write_recording(_log(urdf), tmp_path / "duo.rrd")
    assert not list(tmp_path.glob("*.rrd*"))


def test_the_payload_is_drawn_between_the_hands_and_moves_with_them(tmp_path):
    from cdtsqp.recording.recorder import _pose

    log = make_log(T=30, meta=make_meta(n=4, k=1, payload=[0.05, 0.1, 0.01]))
    store = _store(write_recording(log, tmp_path / "p.rrd"))
    p = _temporal(store, L.PAYLOAD, "Transform3D:translation")
    r = _temporal(store, L.PAYLOAD, "Transform3D:quaternion")  # x, y, z, w
    (p1, r1), (p2, _) = _pose(log.x1), _pose(log.x2)
    np.testing.assert_allclose(p[0], 0.5 * (p1[0] + p2[0]), atol=1e-6)  # midway at the start
    np.testing.assert_allclose(r[0], [0, 0, 0, 1], atol=1e-6)  # world-aligned at the start
    for i in (10, 29):  # rigid with hand 1: its offset in hand 1's frame stays what it was
        R1 = pin.Quaternion(*r1[i]).matrix()
        R10 = pin.Quaternion(*r1[0]).matrix()
        np.testing.assert_allclose(R1.T @ (p[i] - p1[i]), R10.T @ (p[0] - p1[0]), atol=1e-5)
    assert read_recording(tmp_path / "p.rrd").meta.payload == [0.05, 0.1, 0.01]
    plain = _store(write_recording(make_log(T=5), tmp_path / "n.rrd"))
    assert L.PAYLOAD not in {c.entity_path for c in plain.stream().to_chunks()}
