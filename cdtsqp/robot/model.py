"""A two-arm robot: a model file (MJCF or URDF) loaded by Pinocchio, plus its descriptor.

The descriptor (see :mod:`cdtsqp.robot.descriptor`) names the two arms' joints and end-effector frames;
Θ = [θ1; θ2] is arm 1's joints then arm 2's. Joints outside the arms stay at ``q_neutral``.

Pinocchio works in the *model* frame (the model root at the origin): ``data.oMf`` is relative
to the root, and the world pose of a frame is ``base * data.oMf[f]`` (``base_dq`` is the same
placement as a unit dual quaternion, or None when ``base`` is the identity, as
:func:`cdtsqp.robot.kinematics.arm_poses` uses it). :meth:`Robot.mujoco_model` compiles the model file
with its root bodies moved to ``base``, so MuJoCo's poses are world poses.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from cdtsqp import dq
from cdtsqp.data import ROBOTS_DIR
from cdtsqp.errors import InputError, RobotError
from cdtsqp.robot.descriptor import ActuationSpec, Descriptor, read_descriptor
from cdtsqp.robot.sources import resolve_model

if TYPE_CHECKING:  # MuJoCo is imported where a model is compiled (≈0.4 s; not needed for URDF robots)
    import mujoco


def shipped_robots() -> list[str]:
    """Names of the descriptors shipped in ``robots/`` (e.g. ``nao_h25``, ``panda_dual``)."""
    return sorted(p.stem for p in ROBOTS_DIR.glob("*.yaml"))


@dataclass(frozen=True)
class Actuation:
    """Parsed ``actuation`` block, per joint in Θ order (for the MuJoCo simulator)."""

    type: str  # "position" | "velocity"
    kp: np.ndarray  # (n,) [N·m/rad], 0 for a velocity actuation
    kv: np.ndarray  # (n,) [N·m·s/rad]
    forcerange: np.ndarray  # (n, 2) [N·m], ±inf where not given


@dataclass(frozen=True)
class Robot:
    """A loaded two-arm robot. Arrays are read-only; ``data`` is this robot's own workspace."""

    name: str
    description: str
    descriptor_path: Path
    model_path: Path  # the MJCF/URDF file MuJoCo also loads
    model: pin.Model  # root at the origin (see ``base``)
    data: pin.Data
    arm_names: tuple[str, str]
    arm_joints: tuple[tuple[str, ...], tuple[str, ...]]
    joint_names: tuple[str, ...]  # Θ order
    ee_frames: tuple[str, str]
    ee_frame_ids: tuple[int, int]
    q_idx: np.ndarray  # (n,) int: where Θ sits in pinocchio q
    v_idx: np.ndarray  # (n,) int: where Θ̇ sits in pinocchio v
    q_neutral: np.ndarray  # (nq,) full pinocchio q for the joints not in Θ
    q_min: np.ndarray  # (n,) [rad]
    q_max: np.ndarray  # (n,) [rad]
    v_max: np.ndarray  # (n,) [rad/s]
    q_home: np.ndarray  # (n,) [rad]
    base: pin.SE3  # world placement of the model root
    actuation: Actuation | None
    continuous: np.ndarray | None = None  # (n,) bool: continuous joints (pinocchio q = (cos θ, sin θ))
    mujoco_path: Path | None = None  # the MJCF MuJoCo simulates (descriptor mujoco.model); None = model_path
    contact_exclude: tuple[tuple[str, str], ...] = ()  # body pairs without contacts (mujoco.exclude)
    camera: dict | None = None  # rendered frames' camera (mujoco.camera): azimuth, elevation [deg], distance, lookat [m]
    base_dq: np.ndarray | None = field(init=False, repr=False)  # (8,) unit DQ of base; None = identity

    def __post_init__(self) -> None:
        identity = self.base.isIdentity(0.0)
        object.__setattr__(self, "base_dq", None if identity else _ro(dq.from_se3(self.base)))
        if self.continuous is None:
            object.__setattr__(self, "continuous", _ro(np.zeros(len(self.joint_names), dtype=bool)))

    @property
    def n(self) -> int:
        """Number of joints in Θ."""
        return len(self.joint_names)

    @property
    def n1(self) -> int:
        return len(self.arm_joints[0])

    @property
    def n2(self) -> int:
        return len(self.arm_joints[1])

    def full_q(self, theta: np.ndarray) -> np.ndarray:
        """Θ (n,) [rad or m] -> full pinocchio configuration (nq,); a continuous joint's angle θ
        becomes its (cos θ, sin θ) pair."""
        return set_theta(self.q_neutral.copy(), self.q_idx, self.continuous, theta)

    def check_theta(self, theta, source: str = "--q") -> np.ndarray:
        """Return Θ as a finite float64 (n,) array within one turn (2π) beyond each joint's limits,
        or raise InputError naming ``source`` (and the joint)."""
        expected = f"{self.n} finite joint angles [rad] in the order {', '.join(self.joint_names)}"
        try:
            a = np.array(theta, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(source, "", expected, got=repr(theta)[:80]) from None
        if a.shape != (self.n,):
            raise InputError(source, "", expected, got=f"shape {a.shape}")
        bad = [self.joint_names[i] for i in np.flatnonzero(~np.isfinite(a))]
        if bad:
            raise InputError(source, "", expected, got=f"non-finite values for {', '.join(bad)}")
        far = [f"{self.joint_names[i]} = {a[i]:.6g}" for i in np.flatnonzero(
            (a < self.q_min - 2 * np.pi) | (a > self.q_max + 2 * np.pi))]
        if far:
            raise InputError(source, "", "joint angles within one turn (2π rad) of their limits", got=", ".join(far))
        return a

    def with_base(self, base: pin.SE3) -> Robot:
        """A copy of this robot with its root at ``base`` in the world (own model and data)."""
        model = self.model.copy()
        return dataclasses.replace(self, model=model, data=model.createData(), base=pin.SE3(base))

    def ee_placements(self, theta: np.ndarray) -> tuple[pin.SE3, pin.SE3]:
        """World placements of both end-effector frames at Θ (uses and updates ``data``)."""
        pin.framesForwardKinematics(self.model, self.data, self.full_q(theta))
        return tuple(self.base * self.data.oMf[f] for f in self.ee_frame_ids)

    @property
    def sim_model_path(self) -> Path:
        """The model file MuJoCo loads: ``mujoco.model`` of the descriptor, else ``model``."""
        return self.mujoco_path or self.model_path

    def mujoco_model(self) -> mujoco.MjModel:
        """The model file compiled by MuJoCo, with the root bodies moved to ``base``."""
        import mujoco

        try:
            mj = mujoco.MjModel.from_xml_path(str(self.sim_model_path))
        except ValueError as e:
            raise RobotError(str(self.descriptor_path), "model", "a model file MuJoCo can load",
                             got=f"{self.sim_model_path}: {e}") from None
        R, p = self.base.rotation, self.base.translation
        qb = np.empty(4)
        mujoco.mju_mat2Quat(qb, R.reshape(-1))
        for b in np.flatnonzero(mj.body_parentid == 0)[1:]:  # children of the world (skip world)
            mj.body_pos[b] = R @ mj.body_pos[b] + p
            mujoco.mju_mulQuat(mj.body_quat[b], qb, mj.body_quat[b].copy())
        return mj

    def mujoco_indices(self, mj: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        """(qpos addresses, dof addresses) of Θ in a MuJoCo model, matched by joint name."""
        try:
            ids = [mj.joint(name).id for name in self.joint_names]
        except KeyError as e:
            raise RobotError(str(self.model_path), "", "the joints of the descriptor",
                             got=f"missing {e}") from None
        return mj.jnt_qposadr[ids].copy(), mj.jnt_dofadr[ids].copy()


def set_theta(q: np.ndarray, q_idx: np.ndarray, continuous: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Write Θ into the pinocchio configuration ``q`` in place (and return it): ``q[q_idx] = Θ``,
    except a continuous joint (nq = 2) whose pair is ``(cos θ, sin θ)``."""
    q[q_idx] = theta
    if continuous.any():
        th = np.asarray(theta, dtype=np.float64)[continuous]
        q[q_idx[continuous]] = np.cos(th)
        q[q_idx[continuous] + 1] = np.sin(th)
    return q


# Pinocchio joint models an arm may hold: revolute, continuous (revolute unbounded) and prismatic.
REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
CONTINUOUS = ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")
PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


def joint_kind(model: pin.Model, j: int) -> str | None:
    """"revolute", "continuous" or "prismatic" for joint id ``j``; None for any other kind."""
    short = model.joints[j].shortname()
    for kind, names in (("revolute", REVOLUTE), ("continuous", CONTINUOUS), ("prismatic", PRISMATIC)):
        if short in names:
            return kind
    return None


def _resolve(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists() or len(p.parts) > 1:
        return p
    shipped = shipped_robots()
    if str(name_or_path) in shipped:
        return ROBOTS_DIR / f"{name_or_path}.yaml"
    raise RobotError(str(name_or_path), "", f"a shipped robot ({', '.join(shipped)}) or a path to a descriptor YAML")


def _parse_model(model_path: Path, src: str) -> pin.Model:
    """Build the pinocchio model; for MJCF also let MuJoCo check it (and catch the pinocchio traps)."""
    suffix = model_path.suffix.lower()
    if suffix not in (".xml", ".urdf"):
        raise RobotError(src, "model", "an MJCF (.xml) or URDF (.urdf) file", got=str(model_path))
    if not model_path.is_file():
        raise RobotError(src, "model", "an existing model file", got=str(model_path))
    mj = None
    try:
        if suffix == ".xml":
            import mujoco

            mj = mujoco.MjModel.from_xml_path(str(model_path))
            model = pin.buildModelFromMJCF(str(model_path))
        else:
            model = pin.buildModelFromUrdf(str(model_path))
    except Exception as e:  # pinocchio raises RuntimeError/ValueError/IndexError..., MuJoCo ValueError
        why = " ".join(str(e).split())
        raise RobotError(src, "model", "a model file that parses", got=f"{model_path}: {why}") from None
    if mj is not None:
        mj_joints = {mj.joint(i).name for i in range(mj.njnt) if mj.jnt_type[i] != mujoco.mjtJoint.mjJNT_FREE}
        lost = sorted(mj_joints - set(model.names))
        if lost:
            raise RobotError(src, "model", "every body under ONE top-level body of <worldbody> "
                             "(pinocchio parses only the first) and no <frame> elements",
                             got=f"{model_path}: pinocchio lost joints {', '.join(lost)}")
        shifted = [mj.joint(i).name for i in range(mj.njnt)
                   if mj.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE and mj.qpos0[mj.jnt_qposadr[i]] != 0]
        if shifted:
            raise RobotError(src, "model", "joints without ref (pinocchio shifts their limits)",
                             got=f"{model_path}: ref on {', '.join(shifted)}")
    return model


def _per_joint(value, joints: tuple[str, ...], src: str, fld: str, default, width: int = 1) -> np.ndarray:
    """Global value or {joint: value} -> (n,) or (n, 2) array in Θ order."""
    def conv(v):
        if width == 1:
            return float(v)
        return (-float(v), float(v)) if np.isscalar(v) else tuple(map(float, v))
    if value is None:
        return np.array([default] * len(joints), dtype=float)
    if not isinstance(value, dict):
        return np.array([conv(value)] * len(joints), dtype=float)
    for name in value:
        if name not in joints:
            raise RobotError(src, f"{fld}.{name}", f"a joint of the two arms ({', '.join(joints)})")
    missing = [j for j in joints if j not in value]
    if missing:
        raise RobotError(src, fld, "a value for every arm joint (or one global value)",
                         got=f"missing {', '.join(missing)}")
    return np.array([conv(value[j]) for j in joints], dtype=float)


def _actuation(spec: ActuationSpec | None, joints: tuple[str, ...], src: str) -> Actuation | None:
    if spec is None:
        return None
    kp = _per_joint(spec.kp, joints, src, "actuation.kp", 0.0)
    kv = _per_joint(spec.kv, joints, src, "actuation.kv", 0.0)
    fr = _per_joint(spec.forcerange, joints, src, "actuation.forcerange", (-np.inf, np.inf), width=2)
    for i, (lo, hi) in enumerate(fr):
        if not lo < hi:
            raise RobotError(src, f"actuation.forcerange.{joints[i]}", "[lo, hi] with lo < hi [N·m]",
                             got=f"[{lo}, {hi}]")
    return Actuation(spec.type, _ro(kp), _ro(kv), _ro(fr))


def _known_joint(model: pin.Model, jn: str, src: str, fld: str, model_path: Path) -> None:
    if not model.existJointName(jn):
        raise RobotError(src, fld, f"a joint of {model_path.name} ({', '.join(list(model.names)[1:])})", got=repr(jn))


def _ro(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def load_robot(name_or_path: str | Path) -> Robot:
    """Load a shipped robot by name (``nao_h25``) or any descriptor YAML by path."""
    path = _resolve(name_or_path).resolve()
    src = str(path)
    desc: Descriptor = read_descriptor(path)
    model_path = resolve_model(desc.model, path.parent, src)
    model0 = _parse_model(model_path, src)

    arm_joints: list[tuple[str, ...]] = []
    owner: dict[str, str] = {}
    ee_ids: list[int] = []
    for a, arm in enumerate(desc.arms):
        for k, jn in enumerate(arm.joints):
            fld = f"arms[{a}].joints[{k}]"
            _known_joint(model0, jn, src, fld, model_path)
            if jn in owner:
                raise RobotError(src, fld, "each joint in one arm only, once", got=f"{jn!r} already in {owner[jn]}")
            j = model0.getJointId(jn)
            if joint_kind(model0, j) is None:
                raise RobotError(src, fld, "a revolute, continuous or prismatic joint",
                                 got=f"{jn!r}, a {model0.joints[j].shortname()} (nq={model0.nqs[j]}, nv={model0.nvs[j]})")
            owner[jn] = f"arms[{a}]"
        arm_joints.append(tuple(arm.joints))
        fld = f"arms[{a}].end_effector"
        if not model0.existFrame(arm.end_effector):
            cands = [f.name for f in model0.frames if f.type in (pin.FrameType.OP_FRAME, pin.FrameType.BODY)]
            raise RobotError(src, fld, f"a frame of {model_path.name} ({', '.join(cands)})", got=repr(arm.end_effector))
        fid = model0.getFrameId(arm.end_effector)
        support = set(model0.supports[model0.frames[fid].parentJoint])
        if not any(model0.getJointId(jn) in support for jn in arm.joints):
            raise RobotError(src, fld, f"a frame moved by the joints of arms[{a}]",
                             got=f"{arm.end_effector!r} (attached to {model0.names[model0.frames[fid].parentJoint]})")
        ee_ids.append(fid)

    joints = arm_joints[0] + arm_joints[1]
    jids = [model0.getJointId(jn) for jn in joints]
    q_idx = np.array([model0.idx_qs[j] for j in jids], dtype=int)
    continuous = np.array([joint_kind(model0, j) == "continuous" for j in jids], dtype=bool)
    v_idx = np.array([model0.idx_vs[j] for j in jids], dtype=int)

    # Position limits: model, then overrides; they must be finite.
    q_min, q_max = model0.lowerPositionLimit[q_idx].copy(), model0.upperPositionLimit[q_idx].copy()
    q_min[continuous], q_max[continuous] = -np.inf, np.inf  # (cos, sin) bounds are no angle limits
    for jn, (lo, hi) in desc.limits.position.items():
        _known_joint(model0, jn, src, f"limits.position.{jn}", model_path)
        if not lo < hi:
            raise RobotError(src, f"limits.position.{jn}", "[lo, hi] [rad] with lo < hi", got=f"[{lo}, {hi}]")
        if jn in joints:  # limits of joints outside Θ are accepted and unused
            q_min[joints.index(jn)], q_max[joints.index(jn)] = lo, hi
    for i, jn in enumerate(joints):
        if not (np.isfinite(q_min[i]) and np.isfinite(q_max[i]) and abs(q_min[i]) < 1e10 and abs(q_max[i]) < 1e10):
            why = "a continuous joint, which has none" if continuous[i] else "the model has none"
            raise RobotError(src, f"limits.position.{jn}", f"finite position limits [rad] ({why})")
    # Velocity limits: overrides, else the model's (URDF), else an error.
    v_max = model0.velocityLimit[v_idx].copy()
    for jn, v in desc.limits.velocity.items():
        _known_joint(model0, jn, src, f"limits.velocity.{jn}", model_path)
        if jn in joints:
            v_max[joints.index(jn)] = v
    for i, jn in enumerate(joints):
        if jn not in desc.limits.velocity and not (np.isfinite(v_max[i]) and 0 < v_max[i] < 1e10):
            raise RobotError(src, f"limits.velocity.{jn}",
                             f"a velocity limit [rad/s] ({model_path.name} gives none for this joint)")

    # Home pose.
    if isinstance(desc.home, dict):
        unknown = [jn for jn in desc.home if jn not in joints]
        if unknown:
            raise RobotError(src, f"home.{unknown[0]}", f"a joint of the two arms ({', '.join(joints)})")
        missing = [jn for jn in joints if jn not in desc.home]
        if missing:
            raise RobotError(src, "home", f"a value [rad] for each of the {len(joints)} arm joints",
                             got=f"missing {', '.join(missing)}")
        q_home = np.array([desc.home[jn] for jn in joints], dtype=float)
    else:
        if len(desc.home) != len(joints):
            raise RobotError(src, "home", f"{len(joints)} values [rad] in the order {', '.join(joints)}",
                             got=f"{len(desc.home)} values")
        q_home = np.array(desc.home, dtype=float)
    for i, jn in enumerate(joints):
        if not q_min[i] <= q_home[i] <= q_max[i]:
            fld = f"home.{jn}" if isinstance(desc.home, dict) else f"home[{i}]"
            raise RobotError(src, fld, f"a value inside the limits [{q_min[i]:.6g}, {q_max[i]:.6g}] rad of {jn}",
                             got=f"{q_home[i]:.6g}")

    mj = desc.mujoco
    mujoco_path = None
    if mj is not None and mj.model is not None:
        mujoco_path = (path.parent / mj.model).resolve()
        if not mujoco_path.is_file():
            raise RobotError(src, "mujoco.model", "an existing model file for MuJoCo (relative to the descriptor)",
                             got=str(mujoco_path))
    b = desc.base
    base = pin.SE3.Identity() if b is None else pin.SE3(pin.rpy.rpyToMatrix(*b.rpy), np.array(b.position, float))
    model = model0
    return Robot(
        name=desc.name, description=desc.description, descriptor_path=path, model_path=model_path,
        model=model, data=model.createData(),
        arm_names=(desc.arms[0].name, desc.arms[1].name),
        arm_joints=(arm_joints[0], arm_joints[1]), joint_names=joints,
        ee_frames=(desc.arms[0].end_effector, desc.arms[1].end_effector),
        ee_frame_ids=(ee_ids[0], ee_ids[1]),
        q_idx=_ro(q_idx), v_idx=_ro(v_idx), q_neutral=_ro(pin.neutral(model0)),
        q_min=_ro(q_min), q_max=_ro(q_max), v_max=_ro(v_max), q_home=_ro(q_home),
        base=base, actuation=_actuation(desc.actuation, joints, src), continuous=_ro(continuous),
        mujoco_path=mujoco_path, contact_exclude=tuple(tuple(p) for p in (mj.exclude if mj else ())),
        camera=None if mj is None or mj.camera is None else mj.camera.model_dump(),
    )
