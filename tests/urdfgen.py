"""Small synthetic dual-arm URDFs for the bring-your-own-robot tests (written into tmp_path)."""

from __future__ import annotations

from pathlib import Path

_INERTIAL = ('<inertial><origin xyz="0.05 0 0"/><mass value="{m}"/>'
             '<inertia ixx="0.002" iyy="0.003" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>')
_AXES = ("0 0 1", "0 1 0", "1 0 0", "0 1 0", "0 0 1", "0 1 0", "1 0 0")

# A 1 cm ASCII STL tetrahedron.
STL = """solid t
facet normal 0 0 -1
 outer loop
  vertex 0 0 0
  vertex 0.01 0 0
  vertex 0 0.01 0
 endloop
endfacet
facet normal 0 -1 0
 outer loop
  vertex 0 0 0
  vertex 0 0 0.01
  vertex 0.01 0 0
 endloop
endfacet
facet normal -1 0 0
 outer loop
  vertex 0 0 0
  vertex 0 0.01 0
  vertex 0 0 0.01
 endloop
endfacet
facet normal 1 1 1
 outer loop
  vertex 0.01 0 0
  vertex 0 0 0.01
  vertex 0 0.01 0
 endloop
endfacet
endsolid t
"""


def _link(name: str, m: float = 0.5, visual: str = "", collision: str = "") -> str:
    return f'<link name="{name}">{_INERTIAL.format(m=m)}{visual}{collision}</link>'


def _joint(name: str, kind: str, parent: str, child: str, xyz: str, axis: str, velocity: float | None,
           lo: float = -2.0, hi: float = 2.0) -> str:
    lim = ""
    if kind in ("revolute", "prismatic"):
        v = f' velocity="{velocity if velocity is not None else 0}"'  # urdfdom needs the attribute
        lo, hi = (lo, hi) if kind == "revolute" else (-0.1, 0.3)
        lim = f'<limit lower="{lo}" upper="{hi}" effort="10"{v}/>'
    elif kind == "continuous" and velocity is not None:
        lim = f'<limit effort="10" velocity="{velocity}"/>'
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>{lim}</joint>')


def dual_arm_urdf(kinds1=("revolute", "revolute", "revolute"), kinds2=("revolute", "revolute", "revolute"),
                  torso: str | None = None, mesh: str | None = None, no_velocity: tuple[str, ...] = (),
                  name: str = "duo", ee_box: float | None = None, collision_mesh: str | None = None) -> str:
    """A root link, an optional shared torso joint of kind ``torso``, and two arms ``a`` and ``b``
    (joints ``a1..``, ``b1..`` of the given kinds, 0.2 m links, end-effector links ``a_ee``/``b_ee``
    on fixed joints). ``mesh``: a ``filename`` for a visual mesh on every arm link; ``collision_mesh``
    (``filename`` and ``scale``) a collision mesh on every arm link; ``ee_box``: a collision cube
    of that side [m] on each end-effector link."""
    vis = f'<visual><geometry><mesh filename="{mesh}"/></geometry></visual>' if mesh else ""
    col = ""
    if collision_mesh:
        fn, scale = collision_mesh
        col = f'<collision><geometry><mesh filename="{fn}" scale="{scale}"/></geometry></collision>'
    box = f'<collision><geometry><box size="{ee_box} {ee_box} {ee_box}"/></geometry></collision>' if ee_box else ""
    parts = [_link("root", 2.0, '<visual><geometry><box size="0.1 0.3 0.1"/></geometry></visual>')]
    top = "root"
    if torso:
        parts += [_link("torso"), _joint("torso_joint", torso, "root", "torso", "0 0 0.1", "0 0 1", 1.0)]
        top = "torso"
    for s, kinds, y in (("a", kinds1, 0.2), ("b", kinds2, -0.2)):
        parent = top
        for k, kind in enumerate(kinds, start=1):
            jn, ln = f"{s}{k}", f"{s}_link{k}"
            xyz = f"0 {y} 0.2" if k == 1 else "0.2 0 0"
            parts += [_link(ln, visual=vis, collision=col),
                      _joint(jn, kind, parent, ln, xyz, _AXES[k - 1], None if jn in no_velocity else 2.0)]
            parent = ln
        parts += [_link(f"{s}_ee", 0.1, collision=box), f'<joint name="{s}_ee_fixed" type="fixed"><parent link="{parent}"/>'
                  f'<child link="{s}_ee"/><origin xyz="0.15 0 0"/></joint>']
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(parts) + "\n</robot>\n"


def write_package(root: Path, pkg: str = "duo_description", **kw) -> Path:
    """A ROS-style package tree ``root/pkg/{urdf,meshes}`` whose URDF names its mesh as
    ``package://pkg/meshes/tet.stl``; returns the URDF path."""
    (root / pkg / "urdf").mkdir(parents=True, exist_ok=True)
    (root / pkg / "meshes").mkdir(exist_ok=True)
    (root / pkg / "meshes" / "tet.stl").write_text(STL)
    f = root / pkg / "urdf" / "duo.urdf"
    f.write_text(dual_arm_urdf(mesh=f"package://{pkg}/meshes/tet.stl", **kw))
    return f


OBJ = """# a 1 x 2 x 3 box corner fan (8 vertices, 12 triangles)
v 0 0 0
v 1 0 0
v 1 2 0
v 0 2 0
v 0 0 3
v 1 0 3
v 1 2 3
v 0 2 3
f 1 3 2
f 1 4 3
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 2 3 7
f 2 7 6
f 3 4 8
f 3 8 7
f 4 1 5
f 4 5 8
"""
