"""Robot geometry for Rerun from Pinocchio's visual model (any URDF; no MuJoCo).

Pinocchio builds the visual geometry of a URDF (``package://`` resolved by
:func:`cdtsqp.robot.sources.package_dirs`; meshes of any format its mesh loader reads, DAE
included). Each geometry object becomes a static shape under its own entity (a ``Mesh3D`` from the
mesh's vertices and triangles, or a box / cylinder / sphere / capsule), and each entity's world pose
over the run is one ``Transform3D`` column (``pin.updateGeometryPlacements`` at the drawn ticks).
A model whose visual meshes cannot be found or read is drawn as *bones*: one capsule from each
joint to each of its child joints (and to each end-effector-like leaf frame).
Θ maps to Pinocchio's q by joint name (continuous joints as (cos θ, sin θ), as in
:func:`cdtsqp.robot.model.set_theta`); joints outside Θ stay at the neutral configuration.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import rerun as rr

from cdtsqp.errors import RobotError
from cdtsqp.recording import rrd_columns
from cdtsqp.recording.layout import ROBOT, part
from cdtsqp.robot.model import joint_kind, set_theta
from cdtsqp.robot.sources import package_dirs

_BONE_RADIUS = 0.02  # [m]
_BONE_RGBA = (170, 170, 180, 255)


class Scene(NamedTuple):
    """What a recording needs to draw a URDF robot."""

    model: pin.Model
    geom: pin.GeometryModel | None  # None: drawn as bones
    chunks: list  # static Rerun chunks (shapes)
    paths: list[str]  # entity of each drawn object (geometry object, or bone)
    objects: list[int]  # geometry object drawn at each path (when geom is not None)
    bones: list[tuple[int, pin.SE3]]  # (parent joint, placement) of each bone (when geom is None)


def load_model(path: Path) -> pin.Model:
    """The Pinocchio model of a URDF (RobotError naming the file if missing or invalid)."""
    path = Path(path)
    if not path.is_file():
        raise RobotError(str(path), "", "an existing URDF model file", "no such file")
    try:
        return pin.buildModelFromUrdf(str(path))
    except Exception as e:  # pinocchio raises ValueError / RuntimeError with the parser's message
        raise RobotError(str(path), "", "a URDF that Pinocchio can load", " ".join(str(e).split())) from None


def _rgba(c: np.ndarray) -> np.ndarray:
    return (np.clip(np.asarray(c, float), 0, 1) * 255).round().astype(np.uint8)


def _shape(obj: pin.GeometryObject):
    """One geometry object as a Rerun archetype in its own frame (None if not drawable)."""
    g, c = obj.geometry, [_rgba(obj.meshColor)]
    kind = type(g).__name__
    if kind == "Box":
        return rr.Boxes3D(half_sizes=[np.asarray(g.halfSide)], colors=c, fill_mode="solid")
    if kind == "Cylinder":
        return rr.Cylinders3D(lengths=[2 * g.halfLength], radii=[g.radius], colors=c, fill_mode="solid")
    if kind == "Sphere":
        return rr.Ellipsoids3D(half_sizes=[[g.radius] * 3], colors=c, fill_mode="solid")
    if kind == "Capsule":  # Rerun capsules run from 0 to length along +z
        return rr.Capsules3D(lengths=[2 * g.halfLength], radii=[g.radius], translations=[[0, 0, -g.halfLength]],
                             colors=c, fill_mode="solid")
    if hasattr(g, "num_tris") and g.num_tris > 0:
        v = np.asarray(g.vertices(), dtype=np.float32)
        tris = np.array([[t[0], t[1], t[2]] for t in (g.tri_indices(i) for i in range(g.num_tris))], dtype=np.uint32)
        return rr.Mesh3D(vertex_positions=v, triangle_indices=tris, albedo_factor=c[0])
    return None


def _bones(model: pin.Model) -> list[tuple[int, pin.SE3, float]]:
    """(parent joint, placement of a z-axis capsule start, length) from each joint to its children."""
    out = []
    ends: dict[int, list[np.ndarray]] = {}
    for j in range(1, model.njoints):
        ends.setdefault(model.parents[j], []).append(model.jointPlacements[j].translation)
    for f in model.frames:  # leaf frames (end-effectors, tool points) beyond the last joint
        if f.type == pin.FrameType.OP_FRAME or (f.type == pin.FrameType.BODY and f.parentJoint > 0):
            ends.setdefault(f.parentJoint, []).append(f.placement.translation)
    for j, pts in ends.items():
        if j == 0:
            continue
        for p in pts:
            length = float(np.linalg.norm(p))
            if length < 1e-4:
                continue
            z = p / length
            R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), z).matrix()
            out.append((j, pin.SE3(R, np.zeros(3)), length))
    return out


def build_scene(path: Path) -> Scene:
    """The model, its visual geometry (or bones) and the static shape chunks."""
    path = Path(path)
    model = load_model(path)
    geom = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL, package_dirs=package_dirs(path))
    except Exception:  # a mesh missing or unreadable: bones instead (the kinematics are still right)
        geom = None
    chunks, paths, objects, bones = [], [], [], []
    used: set[str] = set()
    if geom is not None:
        for k, obj in enumerate(geom.geometryObjects):
            shape = _shape(obj)
            if shape is None:
                continue
            p = part(obj.name) or f"geom{k}"
            p = p if p not in used else f"{p}_{k}"
            used.add(p)
            paths.append(f"{ROBOT}/{p}")
            objects.append(k)
            chunks.append(rrd_columns.static_chunk(paths[-1], shape))
        if not paths:
            geom = None
    if geom is None:
        paths = []
        for k, (j, M, length) in enumerate(_bones(model)):
            paths.append(f"{ROBOT}/bone_{part(model.names[j])}_{k}")
            bones.append((j, M))
            chunks.append(rrd_columns.static_chunk(paths[-1], rr.Capsules3D(
                lengths=[length], radii=[_BONE_RADIUS], colors=[_BONE_RGBA], fill_mode="solid")))
    return Scene(model, geom, chunks, paths, objects, bones)


def scene(path: Path) -> Scene:
    """:func:`build_scene`, cached per process per file version."""
    path = Path(path)
    if not path.is_file():
        load_model(path)  # raises the RobotError naming the file
    st = path.stat()
    return rrd_columns.cached(("pin_scene", str(path.resolve()), st.st_mtime_ns, st.st_size),
                              lambda: build_scene(path))


def tracks(sc: Scene, joint_names: tuple[str, ...], q: np.ndarray, base: pin.SE3 | None = None,
           source: str = "") -> tuple[np.ndarray, np.ndarray]:
    """World pose of every drawn object at every row of Θ ``q`` (T, n): translations (T, m, 3) [m]
    and quaternions (T, m, 4) x, y, z, w."""
    model = sc.model
    jids = []
    for name in joint_names:
        if not model.existJointName(name):
            raise RobotError(source, f"joint '{name}'", "a joint of the model", "not found")
        jids.append(model.getJointId(name))
    q_idx = np.array([model.idx_qs[j] for j in jids], dtype=int)
    cont = np.array([joint_kind(model, j) == "continuous" for j in jids], dtype=bool)
    data = model.createData()
    gdata = sc.geom.createData() if sc.geom is not None else None
    base = pin.SE3.Identity() if base is None else base
    q0 = pin.neutral(model)
    T = max(len(q), 1)
    m = len(sc.paths)
    pos, quat = np.empty((T, m, 3)), np.empty((T, m, 4))
    for i in range(T):
        qi = set_theta(q0.copy(), q_idx, cont, q[i]) if len(q) else q0
        pin.forwardKinematics(model, data, qi)
        if gdata is not None:
            pin.updateGeometryPlacements(model, data, sc.geom, gdata)
            Ms = [base * gdata.oMg[k] for k in sc.objects]
        else:
            Ms = [base * data.oMi[j] * M for j, M in sc.bones]
        for k, M in enumerate(Ms):
            pos[i, k] = M.translation
            quat[i, k] = pin.Quaternion(M.rotation).coeffs()  # x, y, z, w
    return pos, quat


def poses(cols: rrd_columns.Columns | None, paths: list[str], pos: np.ndarray, quat: np.ndarray) -> list:
    """Add a Transform3D column per moving object to ``cols``; static chunks for the others."""
    return rrd_columns.transforms(cols, paths, pos, quat)
