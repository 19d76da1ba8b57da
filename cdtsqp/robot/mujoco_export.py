"""A MuJoCo model (MJCF) compiled from a URDF at ``robots add`` time, never at run time (docs/design.md §6).

MuJoCo reads URDF but not ``package://`` URIs nor DAE meshes. :func:`export_mujoco` writes
``<out>/<name>.mujoco.urdf`` and ``<out>/<name>_meshes/*.stl``: each ``<collision>`` mesh is resolved
(:func:`cdtsqp.robot.sources.resolve_uri`), loaded by Pinocchio's mesh loader (coal/assimp: DAE,
STL, OBJ, ...) with its scale applied and written as a binary STL of its convex hull (what MuJoCo
collides anyway); visuals are dropped (the
recordings draw the URDF's own visuals through Pinocchio). Fixed links stay bodies
(``fusestatic="false"``), so every end-effector link of the descriptor is a MuJoCo body.

Contact filtering (:func:`contact_exclusions`): contacts between *adjacent* bodies (at most two
moving joints apart, :func:`adjacent`) and between *always-touching* bodies (in contact at every one
of 64 seeded configurations within the limits) are switched off; the pairs are listed in the
descriptor's ``mujoco.exclude`` and applied by the simulator.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from cdtsqp.errors import RobotError
from cdtsqp.robot.sources import resolve_uri

_ALWAYS_SAMPLES = 64


def write_stl(path: Path, vertices: np.ndarray, triangles: np.ndarray) -> None:
    """A binary STL of ``triangles`` (m, 3) indexing ``vertices`` (k, 3) [m]."""
    v = np.asarray(vertices, dtype=np.float32)[np.asarray(triangles, dtype=np.int64)]  # (m, 3, 3)
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    rec = np.zeros(len(v), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"], rec["v"] = n, v
    with open(path, "wb") as f:
        f.write(b"cdtsqp robots add".ljust(80, b" "))
        f.write(np.uint32(len(v)).tobytes())
        f.write(rec.tobytes())


def convex_hull(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of a mesh, triangles wound outward. MuJoCo collides a mesh through its convex
    hull anyway, so nothing changes for contacts, and the files stay small (shipped models)."""
    from scipy.spatial import ConvexHull, QhullError

    v = np.asarray(vertices, dtype=float)
    try:
        hull = ConvexHull(v)
    except (QhullError, ValueError):  # flat or degenerate: keep the mesh as it is
        return v, np.asarray(triangles)
    tri = hull.simplices.copy()
    n = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    flip = np.einsum("ij,ij->i", n, hull.equations[:, :3]) < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    used = np.unique(tri)
    remap = np.full(len(v), -1)
    remap[used] = np.arange(len(used))
    return v[used], remap[tri]


def _load_mesh(path: Path, scale: np.ndarray, src: str) -> tuple[np.ndarray, np.ndarray]:
    import coal

    try:
        bvh = coal.MeshLoader().load(str(path), np.asarray(scale, dtype=float))
    except Exception as e:  # coal raises ValueError/RuntimeError from assimp
        raise RobotError(src, "collision mesh", "a mesh file Pinocchio's loader (assimp) reads",
                         got=f"{path}: {' '.join(str(e).split())}") from None
    tris = np.array([[t[0], t[1], t[2]] for t in (bvh.tri_indices(i) for i in range(bvh.num_tris))], dtype=np.int64)
    return np.asarray(bvh.vertices(), dtype=float), tris


def mujoco_urdf(urdf: Path, mesh_dir: Path, mesh_prefix: str) -> str:
    """The URDF text MuJoCo can compile: visuals dropped, collision meshes as STL files in ``mesh_dir``
    (named ``mesh_prefix/<k>_<stem>.stl`` in the text), a ``<mujoco><compiler>`` block added."""
    src = str(urdf)
    try:
        root = ET.parse(urdf).getroot()
    except ET.ParseError as e:
        raise RobotError(src, "", "a URDF (XML) file", got=str(e)) from None
    done: dict[tuple[str, tuple], str] = {}
    for link in root.iter("link"):
        for vis in link.findall("visual"):
            link.remove(vis)
        for col in link.findall("collision"):
            mesh = col.find("geometry/mesh")
            if mesh is None:
                continue
            uri = mesh.get("filename", "")
            f = resolve_uri(uri, urdf)
            if f is None:
                raise RobotError(src, f"link {link.get('name')!r} collision mesh", "a mesh file that exists "
                                 "(package:// resolves against the file's tree and installed description packages)",
                                 got=repr(uri))
            scale = tuple(float(s) for s in (mesh.get("scale") or "1 1 1").split())
            key = (str(f), scale)
            if key not in done:
                name = f"{len(done)}_{f.stem}.stl"
                # every format (DAE, OBJ, ASCII STL, which MuJoCo does not read either) through
                # Pinocchio's loader, the scale applied, out as a binary STL of its convex hull
                v, t = convex_hull(*_load_mesh(f, np.array(scale), src))
                write_stl(mesh_dir / name, v, t)
                done[key] = f"{mesh_prefix}/{name}"
            mesh.set("filename", done[key])
            if "scale" in mesh.attrib:
                del mesh.attrib["scale"]
    for old in root.findall("mujoco"):
        root.remove(old)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", discardvisual="true", fusestatic="false", strippath="false")
    return ET.tostring(root, encoding="unicode")


def export_mujoco(urdf: Path, out_dir: Path, name: str) -> Path:
    """Write ``out_dir/<name>.mujoco.urdf`` (and its meshes) for MuJoCo from ``urdf``; return its path.

    It stays a URDF (MuJoCo's URDF reader, exact in double precision like Pinocchio's; an MJCF
    written by MuJoCo rounds poses to about 1e-7 m), with the ``<mujoco>`` compiler block."""
    import mujoco

    mesh_dir = out_dir / f"{name}_meshes"
    mesh_dir.mkdir(exist_ok=True)
    text = mujoco_urdf(Path(urdf), mesh_dir, mesh_dir.name)
    tmp = out_dir / f".{name}.mujoco.part.urdf"
    tmp.write_text(text, encoding="utf-8")
    try:
        try:
            mujoco.MjModel.from_xml_path(str(tmp))
        except ValueError as e:  # an inertia breaking the triangle inequality (PR2's): let MuJoCo balance it
            if "balanceinertia" not in str(e):
                raise
            tmp.write_text(text.replace('<compiler ', '<compiler balanceinertia="true" '), encoding="utf-8")
            mujoco.MjModel.from_xml_path(str(tmp))
    except Exception as e:
        tmp.unlink(missing_ok=True)
        raise RobotError(str(urdf), "", "a URDF MuJoCo compiles (after mesh conversion)",
                         got=" ".join(str(e).split())) from None
    out = out_dir / f"{name}.mujoco.urdf"
    os.replace(tmp, out)
    return out


ADJACENT_JOINTS = 2  # bodies at most this many moving joints apart are "adjacent"


def _jointed_ancestors(m, b: int) -> frozenset[int]:
    """The bodies with a joint on the path from the world to body ``b`` (``b`` included)."""
    out = set()
    while b > 0:
        if m.body_jntnum[b] > 0:
            out.add(b)
        b = int(m.body_parentid[b])
    return frozenset(out)


def joints_apart(m, b1: int, b2: int) -> int:
    """How many moving joints separate bodies b1 and b2 in the kinematic tree."""
    return len(_jointed_ancestors(m, b1) ^ _jointed_ancestors(m, b2))


def adjacent(m, b1: int, b2: int) -> bool:
    """At most ``ADJACENT_JOINTS`` moving joints apart (two: crude collision shapes of links on both
    sides of a shoulder or wrist, whose axes meet, overlap in most configurations)."""
    return joints_apart(m, b1, b2) <= ADJACENT_JOINTS


def contacts(m, d) -> list[tuple[str, str]]:
    """Body-name pairs in contact in ``d`` (sorted, without repeats)."""
    out = set()
    for c in d.contact[: d.ncon]:
        b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
        out.add(tuple(sorted((m.body(b1).name, m.body(b2).name))))
    return sorted(out)


def contact_exclusions(mjcf: Path, joints: tuple[str, ...], q_min: np.ndarray, q_max: np.ndarray,
                       seed: int = 0) -> list[tuple[str, str]]:
    """Body pairs whose contacts to switch off: adjacent pairs that touch somewhere in the samples,
    and pairs in contact at every sample (the module's rule)."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(mjcf))
    d = mujoco.MjData(m)
    adr = [m.jnt_qposadr[m.joint(j).id] for j in joints]
    rng = np.random.default_rng(seed)
    seen: dict[tuple[str, str], int] = {}
    ids = {}
    samples = rng.uniform(q_min, q_max, size=(_ALWAYS_SAMPLES, len(joints)))
    for th in samples:
        d.qpos[:] = m.qpos0
        d.qpos[adr] = th
        mujoco.mj_forward(m, d)
        for c in d.contact[: d.ncon]:
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            key = tuple(sorted((m.body(b1).name, m.body(b2).name)))
            ids[key] = (b1, b2)
        for key in set(contacts(m, d)):
            seen[key] = seen.get(key, 0) + 1
    return sorted(k for k, c in seen.items() if c == len(samples) or adjacent(m, *ids[k]))
