"""Write a robot descriptor for a model: ``cdtsqp robots add`` as a library call (docs/design.md §6, §8.3).

:func:`propose` loads the model, finds both arms' chains (:mod:`cdtsqp.robot.chains`), reads the
limits and proposes a home pose; :func:`descriptor_yaml` writes it as a commented YAML;
:func:`add_robot` does both, writes the file and loads it back with :func:`cdtsqp.robot.model.load_robot`
(so what it writes is what every command accepts).

Home rule: among the limits' mid-point and ``SAMPLES`` (8192) seeded samples within the central
60 % of every joint's range (continuous joints: of [-π, π]) — so at least 20 % of the range away
from every limit — with a MuJoCo model (URDF), the poses with the fewest body pairs closer than
``HOME_CLEARANCE`` (contact exclusions aside) come first; then those whose relative rotation
between the hands is at most ``MAX_RELATIVE_ANGLE`` (far from the branch of x_r at π,
docs/design.md §3.2); then the largest ``min(σ1, σ2)``, the smallest singular value of each arm's
own 6×n_k geometric Jacobian at its end-effector (as far from a singularity as sampled).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

from cdtsqp.errors import RobotError
from cdtsqp.robot.chains import discover_arms
from cdtsqp.robot.model import Robot, _parse_model, joint_kind, load_robot, set_theta
from cdtsqp.robot.sources import is_package_ref, resolve_model

CONTINUOUS_RANGE = 2 * np.pi  # [rad] position limits written for a continuous joint: ±2π
HOME_CLEARANCE = 0.05  # [m] distance between non-excluded bodies sought at home (MuJoCo geom margin)
MAX_RELATIVE_ANGLE = np.pi / 3  # [rad] sought bound on the hands' relative rotation at home
SAMPLES = 8192  # poses the home rule samples
_CENTRAL = 0.6  # the sampled share of each joint's range, centred


@dataclass(frozen=True)
class Proposal:
    """What :func:`descriptor_yaml` writes."""

    name: str
    model: str  # as written in the descriptor: PACKAGE:ROBOT or a path relative to it
    model_path: Path
    ee: tuple[str, str]
    arms: tuple[list[str], list[str]]
    kinds: dict[str, str]  # joint -> revolute | continuous | prismatic
    q_min: np.ndarray  # (n,) [rad or m]
    q_max: np.ndarray
    v_max: np.ndarray  # (n,) [rad/s or m/s]
    v_given: list[str]  # joints whose velocity limit the model lacked (given by the user)
    home: np.ndarray  # (n,)
    sigma_min: tuple[float, float]  # each arm's σ_min at home
    mujoco_model: str | None = None  # the MJCF compiled for MuJoCo (relative to the descriptor)
    exclude: list[tuple[str, str]] = ()  # body pairs without contacts: adjacent or always touching
    exclude_home: list[tuple[str, str]] = ()  # ... and those still touching at the home pose
    camera: dict | None = None

    @property
    def joints(self) -> list[str]:
        return self.arms[0] + self.arms[1]


def _sigma_min(model: pin.Model, data: pin.Data, q: np.ndarray, fid: int, vcols: list[int]) -> float:
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, vcols]
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def propose_home(model: pin.Model, ee: tuple[str, str], arms: tuple[list[str], list[str]],
                 q_min: np.ndarray, q_max: np.ndarray, seed: int = 0,
                 touching: Callable[[np.ndarray], int] | None = None,
                 samples: int = SAMPLES) -> tuple[np.ndarray, tuple[float, float]]:
    """The home pose of the module's rule and each arm's σ_min there. With ``touching`` (Θ -> number
    of body pairs too close), the fewest come first; then a relative rotation within
    ``MAX_RELATIVE_ANGLE``; then the largest σ_min (computed only where the first two tie)."""
    joints = arms[0] + arms[1]
    jids = [model.getJointId(j) for j in joints]
    q_idx = np.array([model.idx_qs[j] for j in jids])
    cont = np.array([joint_kind(model, j) == "continuous" for j in jids])
    lo, hi = np.where(cont, -np.pi, q_min), np.where(cont, np.pi, q_max)
    mid, half = (lo + hi) / 2, _CENTRAL * (hi - lo) / 2
    rng = np.random.default_rng(seed)
    cands = np.vstack([mid, rng.uniform(mid - half, mid + half, size=(samples, len(joints)))])
    data = model.createData()
    fids = [model.getFrameId(f) for f in ee]
    cols = [[model.idx_vs[model.getJointId(j)] for j in a] for a in arms]
    q0 = pin.neutral(model)
    best, best_s, best_key = cands[0], (-1.0, -1.0), (np.inf, True, 0.0)
    for th in cands:
        q = set_theta(q0.copy(), q_idx, cont, th)
        pin.framesForwardKinematics(model, data, q)
        R = data.oMf[fids[0]].rotation.T @ data.oMf[fids[1]].rotation
        wide = bool(pin.log3(R) @ pin.log3(R) > MAX_RELATIVE_ANGLE**2)  # x_r near the ±π branch (§3.2)
        if (0, wide) > best_key[:2]:
            continue  # cannot win whatever its σ (and contacts only add)
        near = touching(th) if touching is not None else 0
        if (near, wide) > best_key[:2]:
            continue
        s = tuple(_sigma_min(model, data, q, fids[k], cols[k]) for k in range(2))
        key = (near, wide, -min(s))
        if key < best_key:
            best, best_s, best_key = th, s, key
    return best, best_s


def propose(name: str, model: str, ee1: str, ee2: str, *, arm1: list[str] | None = None,
            arm2: list[str] | None = None, velocity: float | None = None,
            ask: Callable[[str], float] | None = None, out_dir: Path = Path("."),
            mujoco: bool = True, samples: int = SAMPLES) -> Proposal:
    """Everything a descriptor for ``model`` (a file or ``PACKAGE:ROBOT``) needs.

    A joint whose velocity limit the model lacks gets ``velocity`` [rad/s] if given, else
    ``ask(joint)``; with neither, a RobotError names the joint. For a URDF with ``mujoco``, the
    MuJoCo model is written into ``out_dir`` (:func:`cdtsqp.robot.mujoco_export.export_mujoco`), its
    contact exclusions found, and the home pose chosen with the fewest remaining contacts.
    """
    src = str(model)
    model_path = resolve_model(model, Path.cwd(), src, "--model")
    if not model_path.is_file():
        raise RobotError(src, "--model", "an existing URDF or MJCF file, or PACKAGE:ROBOT (example-robot-data:baxter)")
    pm = _parse_model(model_path, str(model_path))
    arms = discover_arms(pm, (ee1, ee2), str(model_path), (arm1, arm2))
    joints = arms[0] + arms[1]
    jids = [pm.getJointId(j) for j in joints]
    kinds = {j: joint_kind(pm, i) for j, i in zip(joints, jids)}
    q_min = np.array([pm.lowerPositionLimit[pm.idx_qs[i]] for i in jids], dtype=float)
    q_max = np.array([pm.upperPositionLimit[pm.idx_qs[i]] for i in jids], dtype=float)
    for k, j in enumerate(joints):
        if kinds[j] == "continuous":
            q_min[k], q_max[k] = -CONTINUOUS_RANGE, CONTINUOUS_RANGE
        elif not (np.isfinite(q_min[k]) and np.isfinite(q_max[k]) and q_min[k] < q_max[k] and abs(q_max[k]) < 1e10):
            raise RobotError(str(model_path), f"joint {j!r}", "finite position limits lo < hi in the model",
                             got=f"[{q_min[k]}, {q_max[k]}]")
    v_max = np.array([pm.velocityLimit[pm.idx_vs[i]] for i in jids], dtype=float)
    v_given = []
    for k, j in enumerate(joints):
        if np.isfinite(v_max[k]) and 0 < v_max[k] < 1e10:
            continue
        if velocity is None and ask is None:
            raise RobotError(str(model_path), f"joint {j!r}", "a velocity limit in the model, or --velocity V "
                             "[rad/s] for the joints that lack one")
        v = float(velocity) if velocity is not None else float(ask(j))
        if not (np.isfinite(v) and v > 0):
            raise RobotError(str(model_path), f"joint {j!r}", "a velocity limit > 0 [rad/s]", got=repr(v))
        v_max[k] = v
        v_given.append(j)
    mj = _mujoco_side(model_path, Path(out_dir), name, joints, q_min, q_max) if mujoco and \
        model_path.suffix.lower() == ".urdf" else None
    home, sig = propose_home(pm, (ee1, ee2), arms, q_min, q_max, touching=mj.count if mj else None,
                             samples=samples)
    written = model if is_package_ref(model) and not Path(model).exists() else \
        os.path.relpath(model_path, Path(out_dir).resolve())
    extra = {}
    if mj is not None:
        extra = dict(mujoco_model=mj.path.name, exclude=mj.exclude, exclude_home=mj.touching(home),
                     camera=_camera(pm, set_theta(pin.neutral(pm), np.array([pm.idx_qs[i] for i in jids]),
                                                  np.array([kinds[j] == "continuous" for j in joints]), home),
                                    (ee1, ee2)))
    return Proposal(name, written, model_path, (ee1, ee2), arms, kinds, q_min, q_max, v_max, v_given, home, sig,
                    **extra)


class _MujocoSide:
    """The MJCF written for MuJoCo, its exclusions, and a counter of the other contacts at a Θ."""

    def __init__(self, path: Path, joints: list[str], exclude: list[tuple[str, str]]):
        import mujoco

        self.path, self.exclude, self._mujoco = path, exclude, mujoco
        self.m = mujoco.MjModel.from_xml_path(str(path))
        self.margin = self.m.geom_margin.copy()
        self.d = mujoco.MjData(self.m)
        self.adr = [self.m.jnt_qposadr[self.m.joint(j).id] for j in joints]
        self._off = set(exclude)

    def touching(self, theta: np.ndarray, clearance: float = 0.0) -> list[tuple[str, str]]:
        """Body pairs (not excluded) closer than ``clearance`` [m] at Θ (0: in contact)."""
        from cdtsqp.robot.mujoco_export import contacts

        self.m.geom_margin[:] = self.margin + clearance
        self.d.qpos[:] = self.m.qpos0
        self.d.qpos[self.adr] = theta
        self._mujoco.mj_forward(self.m, self.d)
        return [p for p in contacts(self.m, self.d) if p not in self._off]

    def count(self, theta: np.ndarray) -> int:
        """Body pairs closer than HOME_CLEARANCE at Θ (what the home rule minimises)."""
        return len(self.touching(theta, HOME_CLEARANCE))


def _mujoco_side(urdf: Path, out_dir: Path, name: str, joints: list[str], q_min: np.ndarray,
                 q_max: np.ndarray) -> _MujocoSide:
    from cdtsqp.robot.mujoco_export import contact_exclusions, export_mujoco

    path = export_mujoco(urdf, out_dir, name)
    lo, hi = np.maximum(q_min, -np.pi), np.minimum(q_max, np.pi)  # continuous joints: one turn
    return _MujocoSide(path, joints, contact_exclusions(path, tuple(joints), lo, hi))


def _camera(model: pin.Model, q: np.ndarray, ee: tuple[str, str]) -> dict:
    """Look at the hands' midpoint at home from the robot's front (+x), 3× the root-to-hands distance away."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    p = [data.oMf[model.getFrameId(f)].translation for f in ee]
    mid = 0.5 * (p[0] + p[1])
    return {"azimuth": 180.0, "elevation": -20.0, "distance": float(np.round(max(3 * np.linalg.norm(mid), 1.0), 2)),
            "lookat": [float(np.round(v, 3)) for v in mid]}


def _flow(x) -> str:
    if isinstance(x, str):
        return x if re.fullmatch(r"[\w./-]+(:[\w.-]+)?", x) else json.dumps(x)
    return yaml.safe_dump(x, default_flow_style=True, width=100, sort_keys=False).strip()


def _num(v: float) -> float:
    return float(np.round(v, 4))


def descriptor_yaml(p: Proposal) -> str:
    """The descriptor of ``p`` as YAML with comments (units, where each value came from)."""
    src = f"{p.model_path.name}" + (f" ({p.model})" if is_package_ref(p.model) else "")
    lines = [f"# {p.name}: written by `cdtsqp robots add` from {src}.",
             "# Fields: README \"Robot descriptors\"; check it with `cdtsqp robots show` / `cdtsqp validate`.",
             f"name: {p.name}", f"description: {_flow(p.name + ' from ' + p.model_path.name)}",
             f"model: {_flow(p.model)}", "", "arms:"]
    for k, arm in enumerate(p.arms):
        lines += [f"  - name: arm{k + 1}   # chain from the arms' common root to {p.ee[k]}",
                  f"    joints: {_flow(arm)}", f"    end_effector: {p.ee[k]}"]
    lines += ["", "# Home [rad; m for prismatic joints], Θ order (arm 1 then arm 2): the pose of the rule in",
              "# cdtsqp/robot/authoring.py, >= 20 % of each range inside the limits, with the smallest",
              f"# singular value of each arm's 6xn Jacobian sigma_min = {p.sigma_min[0]:.3g}, {p.sigma_min[1]:.3g}.",
              f"home: {_flow([_num(v) for v in p.home])}", "", "limits:"]
    cont = [j for j in p.joints if p.kinds[j] == "continuous"]
    if cont:
        lines += ["  # Continuous joints have no position limit in the model; +-2 pi bounds keep the",
                  "  # limit rows of the QP finite [rad].", "  position:"]
        lines += [f"    {j}: [{-CONTINUOUS_RANGE!r}, {CONTINUOUS_RANGE!r}]" for j in cont]
    lines += ["  # Velocity limits [rad/s] (m/s for prismatic joints): "
              + ("from the model, except " + ", ".join(p.v_given) + " (given to robots add)"
                 if p.v_given else "all from the model") + ".", "  velocity:"]
    lines += [f"    {j}: {_num(v)}" for j, v in zip(p.joints, p.v_max)]
    if p.mujoco_model is not None:
        lines += ["", "# For the MuJoCo simulator: the URDF as MuJoCo reads it, written by robots add (collision",
                  "# meshes as convex-hull STLs in the folder beside it; visuals dropped). Position-servo gains are derived from the",
                  "# mass matrix at home (cdtsqp/sim/actuation.py) unless an actuation block gives them.",
                  "mujoco:", f"  model: {_flow(p.mujoco_model)}",
                  "  # Body pairs without contacts: adjacent (at most two moving joints apart) or touching in",
                  "  # every sampled configuration (cdtsqp/robot/mujoco_export.py)"
                  + ("; the last ones still touch at home." if p.exclude_home else "."),
                  "  exclude:"]
        lines += [f"    - {_flow(list(pair))}" for pair in list(p.exclude) + list(p.exclude_home)] or ["    []"]
        if not (list(p.exclude) + list(p.exclude_home)):
            lines[-2] = "  exclude: []"
            lines.pop()
        lines += ["  # Rendered frames (simulator.render): azimuth, elevation [deg], distance, lookat [m].",
                  f"  camera: {_flow(p.camera)}"]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class Added:
    """What :func:`add_robot` wrote: the descriptor file, the proposal and the robot loaded from it."""

    path: Path
    proposal: Proposal
    robot: Robot


def add_robot(name: str, model: str, ee1: str, ee2: str, *, out: Path | None = None, force: bool = False,
              **kw) -> Added:
    """Write the descriptor ``out`` (default ``./NAME.yaml``) for ``model`` and load it back.

    ``kw``: :func:`propose`'s ``arm1``, ``arm2``, ``velocity``, ``ask``, ``mujoco``, ``samples``. An existing ``out`` is
    refused unless ``force``.
    """
    from cdtsqp.errors import InputError

    out = Path(out) if out is not None else Path(f"{name}.yaml")
    if out.suffix not in (".yaml", ".yml"):
        raise InputError("--out", "", "a descriptor file name ending in .yaml", got=str(out))
    if out.exists() and not force:
        raise InputError("--out", "", "a file that does not exist yet (or --force)", got=str(out))
    if not out.parent.is_dir():
        raise InputError("--out", "", "a file in an existing folder", got=str(out))
    p = propose(name, model, ee1, ee2, out_dir=out.parent, **kw)
    tmp = out.with_name(f".{out.name}.part")
    tmp.write_text(descriptor_yaml(p), encoding="utf-8")
    try:
        load_robot(tmp)  # what every command will accept
    except Exception:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, out)
    return Added(out, p, load_robot(out))


def robot_summary(r: Robot) -> dict:
    """A loaded robot's chains (kind, limits [rad or m], v_max, home), frames and files, as a dict."""
    kinds = {jn: joint_kind(r.model, r.model.getJointId(jn)) for jn in r.joint_names}
    q = r.full_q(r.q_home)
    arms = []
    for k in range(2):
        idx = [r.joint_names.index(j) for j in r.arm_joints[k]]
        cols = [int(r.v_idx[i]) for i in idx]
        arms.append({"name": r.arm_names[k], "end_effector": r.ee_frames[k],
                     "sigma_min_home": _sigma_min(r.model, r.model.createData(), q, r.ee_frame_ids[k], cols),
                     "joints": [{"name": r.joint_names[i], "kind": kinds[r.joint_names[i]], "lo": r.q_min[i],
                                 "hi": r.q_max[i], "v_max": r.v_max[i], "home": r.q_home[i]} for i in idx]})
    frames = [f.name for f in r.model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)]
    return {"name": r.name, "description": r.description, "descriptor": str(r.descriptor_path),
            "model": str(r.model_path), "arms": arms, "frames": frames,
            "base": {"position": r.base.translation, "rpy": pin.rpy.matrixToRpy(r.base.rotation)},
            "actuation": None if r.actuation is None else r.actuation.type}
