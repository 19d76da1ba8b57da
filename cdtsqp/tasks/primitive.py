"""A CDTS primitive (Lemmas 1–5) driven to a target h_des (docs/design.md §4).

Poses and orientations use the invariant error ``e = 1 − h* h_des`` the short way round
(``h_des`` negated when ``P(h* h_des)₀ < 0``), ``N = H⁻(h_des) C J``; translations
``e = p_des − p``, ``N = J_p``; the squared distance ``e = d²_des − d²``, ``N = J_d``.
"""

from __future__ import annotations

from math import sqrt
from typing import ClassVar

import numpy as np

from cdtsqp import dq
from cdtsqp.cdts.primitives import PRIMITIVES, Primitive
from cdtsqp.cdts.space import Cdts
from cdtsqp.errors import InputError
from cdtsqp.tasks.base import BuildContext, Task
from cdtsqp.tasks.plan import DIFFERENCE, DISTANCE, INVARIANT, Plan
from cdtsqp.tasks.target import Target
from cdtsqp.tasks.trajectory import Held
from cdtsqp.tasks.trajectory_spec import build_reference
from cdtsqp.tasks.terms import TaskTerms

_CONJ8 = np.diag(dq.C8).copy()  # the signs of C: H⁻(h) C = H⁻(h) * _CONJ8 (column signs)
_CONJ4 = np.diag(dq.C4).copy()
_PLAN_KIND = {"pose": INVARIANT, "orientation": INVARIANT, "translation": DIFFERENCE, "distance": DISTANCE}
_NEEDS = {  # primitive kind -> target fields that must / may be given
    "pose": ({"position"}, {"quaternion", "rpy"}),
    "orientation": (set(), {"quaternion", "rpy"}),
    "translation": ({"position"}, set()),
    "distance": ({"distance"}, set()),
}


class PrimitiveTask(Task):
    """A CDTS primitive driven to a target ``h_des`` (its coefficients, in the primitive's unit).

    ``primitive`` is a :class:`~cdtsqp.cdts.primitives.Primitive` or its name
    (``"absolute_pose"``, ``"relative_distance"``, … — the keys of ``PRIMITIVES``).
    """

    spec_names = tuple(PRIMITIVES)
    primitive_types: ClassVar[dict[str, type]] = PRIMITIVES  # spec name -> primitive (subclasses add theirs)

    def __init__(self, name: str, primitive: Primitive | str, target: np.ndarray, gain: float,
                 weight: float = 1.0, priority: int = 1, tolerance: float = 1e-3):
        if isinstance(primitive, str):
            kinds = type(self).primitive_types
            if primitive not in kinds:
                raise InputError(type(self).__name__, "primitive", f"one of {', '.join(kinds)}", repr(primitive))
            primitive = kinds[primitive]()
        self.name, self.primitive = name, primitive
        self.gain, self.weight, self.priority, self.tolerance = gain, weight, priority, tolerance
        self.dof = primitive.dof
        self._one = np.zeros(primitive.size)  # e = 1 − σ vec(h* h_des): the "1" as a vector
        self._one[0] = 1.0
        self._aim(np.asarray(target, dtype=float))

    def _aim(self, target: np.ndarray) -> None:
        """Drive to ``target`` (coefficients, already checked); its invariant map follows on demand."""
        self.target = target
        self._maps: tuple[np.ndarray, np.ndarray | None] | None = None  # (NC, −NC), built when first read

    @property
    def _NC(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(NC, −NC)`` with NC = H⁻(h_des) C for a pose or an orientation (None otherwise).

        Invariant error: vec(h* h_des) = H⁻(h_des) C vec(h), so e = 1 − σ NC h and N = σ NC J,
        σ = ±1 the short way round. Computed on first use (a compiled level reads NC once, through
        ``plan``; the Python path reads both signs), so a new target costs nothing until read."""
        maps = self._maps
        if maps is None or maps[1] is None:
            NC = self.invariant_map
            if NC is None:
                return None
            maps = self._maps = (NC, -NC)
        return maps

    @property
    def invariant_map(self) -> np.ndarray | None:
        """H⁻(h_des) C for a pose or an orientation, None for a translation or a distance. C is
        diagonal (±1), so H⁻ C is H⁻ with its columns' signs flipped (no matrix product)."""
        maps = self._maps
        if maps is not None:
            return maps[0]
        kind = self.primitive.kind
        if kind == "pose":
            NC = dq.hminus8(self.target) * _CONJ8
        elif kind == "orientation":
            NC = dq.hminus4(self.target) * _CONJ4
        else:
            return None
        self._maps = (NC, None)
        return NC

    def value_and_jacobian(self, c: Cdts, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(h, J_h)`` of the task's primitive at this tick (subclasses may read Θ)."""
        return self.primitive.value_and_jacobian(c)

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        h, J = self.value_and_jacobian(c, theta)
        NC = self._NC
        if NC is None:  # translation, distance: plain difference
            return TaskTerms(self.name, self.target - h, J, self.gain, self.weight, self.dof)
        he = NC[0].dot(h)  # vec(h* h_des)
        if he[0] >= 0.0:  # short way round: σ = +1
            e, N = self._one - he, NC[0].dot(J)
        else:  # σ = −1
            e, N = he + self._one, NC[1].dot(J)
        return TaskTerms(self.name, e, N, self.gain, self.weight, self.dof)

    def feedforward_term(self, c: Cdts, theta: np.ndarray, rate: np.ndarray) -> np.ndarray:
        # invariant error: ė = −N q̇ − σ vec(h* ḣ_des), so f = −σ H⁻(ḣ_des) C h; else f = ḣ_des
        NC = self.invariant_map
        if NC is None:
            return np.asarray(rate, dtype=float)
        h = self.value_and_jacobian(c, theta)[0]
        sign = 1.0 if NC[0].dot(h) >= 0.0 else -1.0
        conj = dq.C8 if h.shape[0] == 8 else dq.C4
        hm = dq.hminus8(rate) if h.shape[0] == 8 else dq.hminus4(rate)
        return -sign * (hm @ conj).dot(h)

    # ---------------------------------------------------------------- what the type owns
    @property
    def spec_name(self) -> str:
        return self.primitive.name

    @property
    def unit(self) -> str:
        return self.primitive.unit

    @property
    def primitives(self) -> tuple[str, ...]:
        return (self.primitive.name,)

    def plan(self, n: int) -> Plan | None:
        kind = _PLAN_KIND.get(self.primitive.kind)
        if kind is None or self.primitive.reads is None:
            return None
        if kind == INVARIANT:
            maps = self._maps  # NC if it is already built, else the kernel builds it from h_des
            return Plan(kind, self.primitive.size, self.primitive.reads, self.target, maps[0] if maps else None)
        return Plan(kind, self.primitive.size, self.primitive.reads, self.target.ravel())

    def with_coefficients(self, target: np.ndarray) -> PrimitiveTask:
        """A copy driven to ``target``, checked (shape, finite, unit norm, the primitive's form) and
        copied; it shares the primitive and everything else with this task, so a target streamed
        every tick costs the checks and one H⁻ (docs/design.md §4.1)."""
        prim = self.primitive
        v = self._checked(target, (prim.size,), f"the coefficients of {prim.name} [{prim.unit}]")
        kind = prim.kind
        if kind == "pose" or kind == "orientation":
            w, x, y, z = v[:4].tolist()
            norm = sqrt(w * w + x * x + y * y + z * z)  # ‖P‖, as np.linalg.norm(v[:4]) to rounding
            if abs(norm - 1.0) > 1e-6:
                raise InputError("set_target", f"targets.{self.name}", f"a unit {kind} (‖P‖ = 1 ± 1e-6)",
                                 f"‖P‖ = {norm:.6g}")
        elif kind == "translation" and v[0] != 0.0:
            raise InputError("set_target", f"targets.{self.name}", "a pure quaternion [0, x, y, z] [m]", f"w = {v[0]}")
        elif kind == "distance" and v[0] <= 0.0:
            raise InputError("set_target", f"targets.{self.name}", "a squared distance > 0 [m²]", repr(v[0]))
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)  # name, primitive, gain, weight, priority, tolerance, feedforward
        new.__dict__.pop("trajectory", None)  # a constant target: no reference
        new._aim(v)
        return new

    @classmethod
    def check_target(cls, spec_name: str, target: Target | None) -> None:
        kind = cls.primitive_types[spec_name].kind
        if target is not None and target.trajectory() is not None:
            return _check_trajectory(spec_name, kind, target)
        given = set() if target is None else target.given() - {"rate"}  # a rate fits any constant target
        _check_fields(spec_name, kind, given)

    @classmethod
    def from_spec(cls, spec_name: str, name: str, target: Target | None, common: dict[str, float],
                  ctx: BuildContext) -> PrimitiveTask:
        prim = cls.make_primitive(spec_name, ctx)
        assert target is not None  # check_target requires one
        start = cls.start_value(prim, ctx) if target.relative else None
        if target.trajectory() is None:
            task = cls(name, prim, target_coefficients(prim, target, start), **common)
            if target.rate is not None:  # a constant target moving at ḣ_des (the service's feed-forward)
                if len(target.rate) != prim.size:
                    raise ctx.error(ctx.source, ctx.field + ".rate", f"{prim.size} numbers: the rate of the "
                                    f"{prim.name} coefficients [{prim.unit}/s]", f"{len(target.rate)}")
                task.trajectory = Held(prim.kind, task.target, np.asarray(target.rate, dtype=float))
            return task

        def coefficients(fields: dict) -> np.ndarray:
            return target_coefficients(prim, Target(**fields, relative=target.relative), start)

        try:
            ref = build_reference(prim.kind, target, coefficients, ctx.source, ctx.field)
        except ValueError as exc:
            raise ctx.error(ctx.source, ctx.field, "a valid trajectory", str(exc)) from None
        task = cls(name, prim, ref.at(0.0)[0], **common)
        task.trajectory = ref
        return task


    @classmethod
    def make_primitive(cls, spec_name: str, ctx: BuildContext) -> Primitive:
        """The primitive a spec's ``primitive:`` names (subclasses may read the context)."""
        return cls.primitive_types[spec_name]()

    @classmethod
    def start_value(cls, prim: Primitive, ctx: BuildContext) -> np.ndarray:
        """The primitive's value at the start (relative targets refer to it)."""
        return prim.value(ctx.start())


def _check_trajectory(spec_name: str, kind: str, target: Target) -> None:
    """A trajectory target: one trajectory field, no constant value beside it, fitting waypoints."""
    given = target.given()
    if target.rate is not None:
        raise ValueError("rate (a feed-forward) is for a constant target; a trajectory has its own rate")
    if len(given) != 1:
        raise ValueError(f"a trajectory target has one of waypoints|samples|circle and no other value; "
                         f"got {sorted(given)}")
    if target.circle is not None and (kind not in ("pose", "translation") or not target.relative):
        raise ValueError(f"a circle is for a pose or a translation and starts at the start value "
                         f"(relative: true); {spec_name} is a {kind}, relative: {target.relative}")
    for i, w in enumerate(target.waypoints or ()):
        try:
            _check_fields(spec_name, kind, {k for k in ("position", "quaternion", "rpy", "distance")
                                            if getattr(w, k) is not None})
        except ValueError as exc:
            raise ValueError(f"waypoints[{i}]: {exc}") from None


def _check_fields(spec_name: str, kind: str, given: set[str]) -> None:
    """ValueError saying what is needed when the value fields ``given`` do not fit the primitive."""
    must, may = _NEEDS[kind]
    if not must <= given or not given <= must | may or (may and not must and not given & may) \
            or {"quaternion", "rpy"} <= given:
        need = " + ".join(sorted(must)) + (" + one of quaternion|rpy" if may else "")
        raise ValueError(f"{spec_name} needs a target with {need}; got {sorted(given) or 'none'}")
    if kind == "pose" and not given & may:
        raise ValueError(f"{spec_name} needs an orientation too (quaternion or rpy)")


def target_coefficients(prim: Primitive, t: Target, start: np.ndarray | None) -> np.ndarray:
    """The coefficients of ``t`` for primitive ``prim``: absolute, or relative to ``start`` (the
    primitive's value that a relative target refers to): translations and distances add,
    rotations compose on the right."""
    kind = prim.kind
    if kind == "pose":
        offset = dq.from_rt(t.rotation(), np.asarray(t.position))
        return dq.mul(start, offset) if start is not None else offset
    if kind == "orientation":
        r = t.rotation()
        return dq.qmul(start, r) if start is not None else r
    if kind == "translation":
        p = np.concatenate([[0.0], t.position])
        return start + p if start is not None else p
    d = float(t.distance)
    if start is not None:
        d += float(np.sqrt(start[0]))
    return np.array([d * d])  # the primitive is the squared distance [m²]
