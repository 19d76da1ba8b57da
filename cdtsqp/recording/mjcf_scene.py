"""Robot geometry from an MJCF for Rerun, which has no MJCF loader.

Each drawable geom is a static chunk under its body's entity (in the body frame), built once per
process per model file (:func:`geometry`); each body's world pose is computed from the logged Θ
with ``mujoco.mj_kinematics`` for every tick at write time and written as one ``Transform3D``
column per moving body (a flat hierarchy of world poses, so no parent-relative poses need
deriving). Θ maps to ``qpos`` by joint name; joints of the model that the run does not control
stay at ``qpos0``.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
import rerun as rr

from cdtsqp.errors import RobotError
from cdtsqp.recording import rrd_columns
from cdtsqp.recording.layout import ROBOT, part

_G = mujoco.mjtGeom  # compare model fields through int(): numpy ints never equal these enums
_PLANE_HALF = 2.0  # [m] half-size drawn for an infinite MJCF plane (size 0)
_FLOOR_RGBA = (58, 62, 70, 255)  # a dark floor: the white of an untextured plane drowns the robot
_PLANE_THICK = 0.0005  # [m] half-thickness of the box drawn for a plane


class BodyTracks(NamedTuple):
    """World poses of the bodies that carry geometry, over the run."""

    paths: dict[int, str]  # body id -> entity path
    xpos: np.ndarray  # [m] (T, nbody, 3)
    xquat: np.ndarray  # [1] (T, nbody, 4) w, x, y, z


def load_model(path: Path) -> mujoco.MjModel:
    """Load an MJCF (RobotError naming the file if it is missing or invalid)."""
    path = Path(path)
    if not path.is_file():
        raise RobotError(str(path), "", "an existing MJCF model file", "no such file")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except Exception as e:  # mujoco raises ValueError with the parser's message
        raise RobotError(str(path), "", "an MJCF that MuJoCo can load", str(e).strip()) from None


def qpos_addresses(model: mujoco.MjModel, joint_names: tuple[str, ...], source: str) -> np.ndarray:
    """qpos index of each named 1-DOF joint (hinge or slide)."""
    adr = []
    for name in joint_names:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise RobotError(source, f"joint '{name}'", "a joint of the model", "not found")
        if mujoco.mjtJoint(int(model.jnt_type[j])) not in (mujoco.mjtJoint.mjJNT_HINGE,
                                                         mujoco.mjtJoint.mjJNT_SLIDE):
            raise RobotError(source, f"joint '{name}'", "a hinge or slide joint",
                             f"type {mujoco.mjtJoint(model.jnt_type[j]).name}")
        adr.append(int(model.jnt_qposadr[j]))
    return np.asarray(adr, dtype=np.intp)


def _rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    mat = model.geom_matid[g]
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    return (np.clip(rgba, 0, 1) * 255).round().astype(np.uint8)


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    return wxyz[..., [1, 2, 3, 0]]


def _shape(model: mujoco.MjModel, g: int):
    """Geom g as a Rerun archetype placed in its body frame (None for types not drawn).

    The shape carries its own pose (centers/translations + quaternions), so each geom costs one
    static log; meshes, which have no such fields, get a Transform3D on the geom entity instead.
    """
    s, c, kind = model.geom_size[g], [_rgba(model, g)], _G(int(model.geom_type[g]))
    pos, quat = model.geom_pos[g], model.geom_quat[g]
    rot = [_xyzw(quat)]

    def along_z(dz: float) -> list[np.ndarray]:  # [m] a point on the geom's z axis, body frame
        v = np.zeros(3)
        mujoco.mju_rotVecQuat(v, np.array([0.0, 0.0, dz]), quat)
        return [pos + v]

    if kind == _G.mjGEOM_CAPSULE:  # Rerun capsules run from 0 to length along +Z: shift by −half
        return rr.Capsules3D(lengths=[2 * s[1]], radii=[s[0]], translations=along_z(-s[1]),
                             quaternions=rot, colors=c, fill_mode="solid")
    if kind == _G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * s[1]], radii=[s[0]], centers=[pos], quaternions=rot,
                              colors=c, fill_mode="solid")
    if kind in (_G.mjGEOM_SPHERE, _G.mjGEOM_ELLIPSOID):
        half = [s[0]] * 3 if kind == _G.mjGEOM_SPHERE else s
        return rr.Ellipsoids3D(half_sizes=[half], centers=[pos], quaternions=rot, colors=c,
                               fill_mode="solid")
    if kind == _G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[s], centers=[pos], quaternions=rot, colors=c,
                          fill_mode="solid")
    if kind == _G.mjGEOM_PLANE:
        hx, hy = (v if v > 0 else _PLANE_HALF for v in s[:2])
        return rr.Boxes3D(half_sizes=[[hx, hy, _PLANE_THICK]], centers=along_z(-_PLANE_THICK),
                          quaternions=rot, colors=[_FLOOR_RGBA], fill_mode="solid")
    if kind == _G.mjGEOM_MESH:
        mid = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        f0, nf = model.mesh_faceadr[mid], model.mesh_facenum[mid]
        return [rr.Transform3D(translation=pos, quaternion=rot[0]),
                rr.Mesh3D(vertex_positions=model.mesh_vert[v0:v0 + nv],
                          triangle_indices=model.mesh_face[f0:f0 + nf], albedo_factor=c[0])]
    return None  # heightfields, SDFs...: not drawn


class Geometry(NamedTuple):
    """A model's drawable geoms as static Rerun chunks, and the entity of each body carrying some."""

    chunks: list  # rerun.chunk.Chunk, static
    paths: dict[int, str]  # body id -> entity path


def _geometry(model: mujoco.MjModel) -> Geometry:
    names = [model.body(b).name or f"body{b}" for b in range(model.nbody)]
    used: set[str] = set()
    paths: dict[int, str] = {}
    chunks = []
    for g in range(model.ngeom):
        if model.geom_group[g] >= 3 or _rgba(model, g)[3] == 0:
            continue  # MuJoCo hides groups 3-5 by default; alpha 0 is invisible
        shape = _shape(model, g)
        if shape is None:
            continue
        b = int(model.geom_bodyid[g])
        if b not in paths:
            p = part(names[b])
            p = p if p not in used else f"{p}_{b}"
            used.add(p)
            paths[b] = f"{ROBOT}/{p}"
        gpath = f"{paths[b]}/{part(model.geom(g).name or 'geom')}_{g}"
        chunks.append(rrd_columns.static_chunk(gpath, *(shape if isinstance(shape, list) else [shape])))
    return Geometry(chunks, paths)


def geometry(model: mujoco.MjModel, path: Path | None = None) -> Geometry:
    """Static chunks of every drawable geom under its body; cached per model file (path, mtime)."""
    if path is None:
        return _geometry(model)
    st = Path(path).stat()
    return rrd_columns.cached(("mjcf_geometry", str(Path(path).resolve()), st.st_mtime_ns, st.st_size),
                              lambda: _geometry(model))


def body_tracks(model: mujoco.MjModel, qadr: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World pose of every body at every tick: xpos (T, nbody, 3) [m], xquat (T, nbody, 4) wxyz."""
    data = mujoco.MjData(model)
    T = max(len(q), 1)  # with no ticks, the pose at qpos0
    qpos = np.tile(model.qpos0, (T, 1))
    if len(q):
        qpos[:, qadr] = q
    xpos = np.empty((T, model.nbody, 3))
    xquat = np.empty((T, model.nbody, 4))
    d_qpos, d_xpos, d_xquat, kinematics = data.qpos, data.xpos, data.xquat, mujoco.mj_kinematics
    for i in range(T):  # one mj_kinematics call a tick; a numpy version of the recursion is no faster at NAO size
        d_qpos[:] = qpos[i]
        kinematics(model, data)
        xpos[i] = d_xpos
        xquat[i] = d_xquat
    return xpos, xquat


def body_poses(cols: rrd_columns.Columns | None, paths: dict[int, str], xpos: np.ndarray,
               xquat: np.ndarray) -> list:
    """Add a Transform3D column per moving body to ``cols``; return static chunks for the others.

    With ``cols`` None (no ticks) every body gets its static pose at qpos0.
    """
    bodies = list(paths)
    return rrd_columns.transforms(cols, list(paths.values()), xpos[:, bodies], _xyzw(xquat[:, bodies]))
