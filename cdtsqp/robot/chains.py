"""Each arm's joint chain, found from the model: the moving joints from the two end-effectors'
common root down to each end-effector (docs/design.md §8, "Bring your own robot").

A joint that moves *both* end-effectors (a torso, a lift) is refused: the CDTS Jacobians of the
paper (Eq. 5-6) take Θ = [θ1; θ2] with each joint in one arm, so such a joint must be assigned
explicitly (``--arm1``/``--arm2``: in one arm, or in neither, where it stays at its neutral value).
"""

from __future__ import annotations

import pinocchio as pin

from cdtsqp.errors import RobotError
from cdtsqp.robot.model import joint_kind


def frame_id(model: pin.Model, frame: str, src: str, fld: str) -> int:
    """The id of a frame (URDF link, MJCF site/body, any pinocchio frame), or RobotError naming it."""
    if not model.existFrame(frame):
        cands = [f.name for f in model.frames if f.type in (pin.FrameType.OP_FRAME, pin.FrameType.BODY)]
        raise RobotError(src, fld, f"a frame of the model ({', '.join(cands)})", got=repr(frame))
    return model.getFrameId(frame)


def support_joints(model: pin.Model, fid: int) -> list[str]:
    """The moving joints from the root to frame ``fid`` (root first)."""
    j = model.frames[fid].parentJoint
    return [model.names[k] for k in model.supports[j] if k > 0 and model.nvs[k] > 0]


def _check_kinds(model: pin.Model, joints: list[str], src: str, fld: str) -> None:
    for k, jn in enumerate(joints):
        if not model.existJointName(jn):
            raise RobotError(src, f"{fld}[{k}]", f"a joint of the model ({', '.join(list(model.names)[1:])})",
                             got=repr(jn))
        j = model.getJointId(jn)
        if joint_kind(model, j) is None:
            raise RobotError(src, f"{fld}[{k}]", "a revolute, continuous or prismatic joint",
                             got=f"{jn!r}, a {model.joints[j].shortname()}")


def discover_arms(model: pin.Model, ee: tuple[str, str], src: str,
                  arms: tuple[list[str] | None, list[str] | None] = (None, None)) -> tuple[list[str], list[str]]:
    """Joint lists of arm 1 and arm 2 (root to tip): given ones are checked, missing ones found.

    ``src`` names the model for the errors; the fields are ``--ee1``/``--ee2`` and ``--arm1``/``--arm2``.
    """
    fids = [frame_id(model, f, src, f"--ee{k + 1}") for k, f in enumerate(ee)]
    sup = [support_joints(model, f) for f in fids]
    shared = [jn for jn in sup[0] if jn in sup[1]]
    out: list[list[str]] = []
    for k in range(2):
        fld = f"--arm{k + 1}"
        given = arms[k]
        if given is not None:
            _check_kinds(model, given, src, fld)
            off = [jn for jn in given if jn not in sup[k]]
            if off:
                raise RobotError(src, fld, f"joints that move {ee[k]!r} ({', '.join(sup[k])})",
                                 got=f"{', '.join(off)} do(es) not")
            out.append(list(given))
            continue
        if shared:
            raise RobotError(src, fld, f"arms that share no joint; {', '.join(shared)} move(s) both "
                             f"{ee[0]!r} and {ee[1]!r}: give --arm1 and --arm2 (a shared joint in one "
                             "arm, or in neither, where it stays at its neutral value)")
        chain = [jn for jn in sup[k] if jn not in shared]
        if not chain:
            raise RobotError(src, f"--ee{k + 1}", "an end-effector frame moved by at least one joint",
                             got=repr(ee[k]))
        _check_kinds(model, chain, src, fld)
        out.append(chain)
    dup = [jn for jn in out[0] if jn in out[1]]
    if dup:
        raise RobotError(src, "--arm2", "each joint in one arm only", got=f"{', '.join(dup)} also in --arm1")
    return out[0], out[1]
