"""Per-joint actuator parameters: the robot's ``actuation`` (descriptor), overridden by the sim spec.

The robot gives arrays in Θ order (``cdtsqp.robot.model.Actuation``); the sim spec gives each of
``type``, ``kp``, ``kv``, ``forcerange`` once for all joints or as ``{joint name: value}``.
A field set in the sim spec replaces the robot's field.

Position servos without ``kp`` anywhere, of a robot whose descriptor names a ``mujoco.model`` (what
``cdtsqp robots add`` writes for a URDF), get gains from the mass matrix at home (``derived_gains``;
other robots still need ``kp``):
``kp_i = ω² M_ii``, ``kv_i = 2 ω M_ii`` with ``ω = 80 rad/s`` — each joint alone a critically damped
servo of natural frequency ω on its own diagonal inertia [kg·m²] (``pin.crba`` at Θ_home; the other
joints still). A joint of zero inertia gets the smallest positive one of the arm joints.
"""

from __future__ import annotations

from typing import Any, Mapping, NamedTuple

import numpy as np

from cdtsqp.errors import SpecError


class Actuation(NamedTuple):
    """Resolved actuation, arrays in Θ order."""

    type: str  # "position" | "velocity"
    kp: np.ndarray  # (n,) [N·m/rad], zeros in velocity mode
    kv: np.ndarray | None  # (n,) [N·m·s/rad]; None or 0 (position mode) = critically damped servo
    force_lo: np.ndarray  # (n,) [N·m], -inf = unlimited
    force_hi: np.ndarray  # (n,) [N·m], +inf = unlimited


def _field(block: Any, name: str) -> Any:
    if block is None:
        return None
    if isinstance(block, Mapping):
        return block.get(name)
    return getattr(block, name, None)


def _per_joint(value: Any, joints: list[str], field: str, source: str) -> np.ndarray:
    """A scalar, an (n,) array or a {joint: value} mapping -> (n,) array (a mapping names every joint)."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        return value.astype(np.float64)
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(joints))
        missing = [j for j in joints if j not in value]
        if unknown or missing:
            raise SpecError(source, field, f"one value per joint of {joints}",
                            f"unknown {unknown}, missing {missing}")
        return np.array([float(value[j]) for j in joints])
    return np.full(len(joints), float(value))


def _force_range(value: Any, joints: list[str], field: str, source: str) -> tuple[np.ndarray, np.ndarray]:
    """b (meaning [-b, b]), a pair (lo, hi), {joint: either}, or an (n, 2) array -> (lo, hi) arrays."""
    n = len(joints)
    if value is None:
        return np.full(n, -np.inf), np.full(n, np.inf)
    if isinstance(value, np.ndarray) and value.shape == (n, 2):
        return value[:, 0].astype(np.float64), value[:, 1].astype(np.float64)
    per = value if isinstance(value, Mapping) else {j: value for j in joints}
    if sorted(per) != sorted(joints):
        raise SpecError(source, field, f"one force range per joint of {joints}", repr(sorted(per)))
    lo, hi = np.empty(n), np.empty(n)
    for i, j in enumerate(joints):
        v = per[j]
        lo[i], hi[i] = (-float(v), float(v)) if np.isscalar(v) else (float(v[0]), float(v[1]))
        if not lo[i] < hi[i]:
            raise SpecError(source, field, "a force range lo < hi [N·m]", f"{j}: {v!r}")
    return lo, hi


SERVO_OMEGA = 80.0  # [rad/s] natural frequency of the derived position servos


def derived_gains(robot, omega: float = SERVO_OMEGA) -> tuple[np.ndarray, np.ndarray]:
    """(kp [N·m/rad], kv [N·m·s/rad]) in Θ order from the diagonal of the mass matrix at home (module rule)."""
    import pinocchio as pin

    M = pin.crba(robot.model, robot.model.createData(), robot.full_q(robot.q_home))
    Mii = np.diag(M)[np.asarray(robot.v_idx)].copy()  # [kg·m²] (kg for a prismatic joint)
    pos = Mii[Mii > 0]
    Mii[Mii <= 0] = pos.min() if pos.size else 1.0
    return omega**2 * Mii, 2.0 * omega * Mii


def resolve_actuation(robot, override: Any = None, source: str = "sim", prefix: str = "simulator.actuation") -> Actuation:
    """Merge ``robot.actuation`` (descriptor) with ``override`` (sim spec); fields set in the override win."""
    base = getattr(robot, "actuation", None)
    joints = list(robot.joint_names)

    def pick(name: str) -> Any:
        v = _field(override, name)
        return _field(base, name) if v is None else v

    kind = pick("type") or "position"
    kp, kv = pick("kp"), pick("kv")
    if kind == "position" and kp is None and getattr(robot, "mujoco_path", None) is not None:
        kp, derived_kv = derived_gains(robot)
        kv = derived_kv if kv is None else kv
    if kind == "position" and kp is None:
        raise SpecError(source, f"{prefix}.kp",
                        "a position-servo stiffness kp [N·m/rad] (the robot descriptor gives none)")
    if kind == "velocity" and kv is None:
        raise SpecError(source, f"{prefix}.kv",
                        "a velocity gain kv [N·m·s/rad] (the robot descriptor gives none)")
    kp_arr = np.zeros(len(joints)) if kind == "velocity" else _per_joint(kp, joints, f"{prefix}.kp", source)
    kv_arr = None if kv is None else _per_joint(kv, joints, f"{prefix}.kv", source)
    if np.any(kp_arr < 0) or (kv_arr is not None and np.any(kv_arr < 0)):
        raise SpecError(source, prefix, "gains kp, kv ≥ 0", f"kp={kp!r}, kv={kv!r}")
    lo, hi = _force_range(pick("forcerange"), joints, f"{prefix}.forcerange", source)
    return Actuation(kind, kp_arr, kv_arr, lo, hi)
