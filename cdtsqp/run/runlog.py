"""The run log: one row per control tick in preallocated numpy buffers, plus sparse text events.

The run loop calls :meth:`RunLog.append` once per tick (no allocation except a rare
doubling of the buffers when ``capacity`` was too small). After the run the log is summarised
(:mod:`cdtsqp.run.summary`) and written to a Rerun recording (:mod:`cdtsqp.recording.recorder`), which
:mod:`cdtsqp.recording.reader` reads back into an identical RunLog.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from datetime import datetime, timezone
from typing import Any, NamedTuple

import numpy as np

from cdtsqp.version import __version__

#: Solver status names that count as success; any other status counts as a solver failure.
SUCCESS_STATUSES = frozenset({"ok", "relaxed"})  # relaxed: constraint rows gave way (control/relax.py)
EVENT_LEVELS = ("info", "warn", "error")


def _utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _plain(x: Any) -> Any:
    """JSON-able plain Python (numpy scalars/arrays, paths, tuples converted), for the config."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    return str(x)


@dataclass(eq=False)
class RunMeta:
    """What a run was: spec, controller, robot, limits and targets (stored in every recording).

    tolerances: task name -> convergence tolerance on the task's error norm, in that task's unit.
    targets: task name -> target coefficients (concatenated over the task's primitives).
    task_primitives: task name -> primitive names (``absolute_pose``, ``relative_translation``...)
        in the order of the target coefficients; optional, used to draw targets.
    task_units: task name -> unit of the task's error (``Task.unit``); optional (older recordings).
    """

    spec_name: str
    spec_path: str
    controller: str
    controller_config: dict[str, Any]
    robot: str
    descriptor_path: str
    model_path: str
    joint_names: tuple[str, ...]
    task_names: tuple[str, ...]
    tolerances: dict[str, float]
    dt: float  # [s] control period
    duration: float  # [s] requested run length
    simulator: str  # "kinematic" | "mujoco" | ...
    q_min: np.ndarray  # [rad] (n,)
    q_max: np.ndarray  # [rad] (n,)
    v_max: np.ndarray  # [rad/s] (n,)
    targets: dict[str, list[float]]
    cdtsqp_version: str = __version__
    created_utc: str = field(default_factory=_utc_now)
    task_primitives: dict[str, list[str]] = field(default_factory=dict)
    task_units: dict[str, str] = field(default_factory=dict)  # task name -> unit of e (the task's own)
    # A run cut short by an interrupt (SIGINT/SIGTERM) or a crash of its controller: the log holds
    # the ticks computed before it, and incomplete_reason says why (docs/design.md §7).
    incomplete: bool = False
    incomplete_reason: str = ""
    # Moving targets (docs/design.md §4.1): task -> tracking metrics after the spec's settle time
    # (cdtsqp/run/tracking.py), and task -> the reference positions [m] at (up to 2000) logged ticks.
    tracking: dict[str, dict[str, Any]] = field(default_factory=dict)
    reference_paths: dict[str, list[list[float]]] = field(default_factory=dict)
    # The spec's constraints (docs/design.md §5.7), name -> {"kind", "unit" (of the margin),
    # "influence"}; ``constraints_enforced`` is False for a controller that ignores them.
    constraints: dict[str, dict[str, Any]] = field(default_factory=dict)
    constraints_enforced: bool = False
    # The object carried in the simulator (MuJoCo's payload): half sizes [m]; the recording draws it,
    # rigid with hand 1 (``payload_grasp`` "rigid") or at the absolute pose x_a ("carried").
    payload: list[float] | None = None
    payload_grasp: str = "rigid"

    def __post_init__(self) -> None:
        self.spec_path, self.descriptor_path, self.model_path = (
            str(self.spec_path), str(self.descriptor_path), str(self.model_path))
        self.joint_names = tuple(str(j) for j in self.joint_names)
        self.task_names = tuple(str(k) for k in self.task_names)
        n = len(self.joint_names)
        for name in ("q_min", "q_max", "v_max"):
            a = np.array(getattr(self, name), dtype=np.float64).reshape(-1)
            if a.shape != (n,):
                raise ValueError(f"RunMeta.{name}: expected {n} values (one per joint), got {a.shape}")
            setattr(self, name, a)
        missing = [k for k in self.task_names if k not in self.tolerances]
        if missing:
            raise ValueError(f"RunMeta.tolerances: no tolerance for task(s) {missing}")
        self.tolerances = {str(k): float(v) for k, v in self.tolerances.items()}
        self.controller_config = _plain(dict(self.controller_config))
        self.targets = {str(k): [float(x) for x in np.ravel(v)] for k, v in self.targets.items()}
        self.task_primitives = {str(k): [str(p) for p in v] for k, v in self.task_primitives.items()}
        self.task_units = {str(k): str(v) for k, v in self.task_units.items()}
        self.incomplete, self.incomplete_reason = bool(self.incomplete), str(self.incomplete_reason)
        self.tracking = {str(k): {str(a): (None if v is None else float(v)) for a, v in m.items()}
                         for k, m in self.tracking.items()}
        self.reference_paths = {str(k): [[float(x) for x in p] for p in v] for k, v in self.reference_paths.items()}
        self.constraints = {str(k): _plain(dict(v)) for k, v in self.constraints.items()}
        self.constraints_enforced = bool(self.constraints_enforced)
        self.payload_grasp = str(self.payload_grasp)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (arrays as lists of floats; floats round-trip exactly in JSON)."""
        d = asdict(self)
        for name in ("q_min", "q_max", "v_max"):
            d[name] = [float(x) for x in getattr(self, name)]
        d["joint_names"], d["task_names"] = list(self.joint_names), list(self.task_names)
        return d

    def task_unit(self, name: str) -> str:
        """Unit of task ``name``'s error, as the task stated it (``task_units``); for recordings
        older than that field, the unit of its CDTS primitives, else "?" (never guessed from a name)."""
        if name in self.task_units:
            return self.task_units[name]
        from cdtsqp.cdts.primitives import PRIMITIVES

        units = {PRIMITIVES[p].unit if p in PRIMITIVES else "?" for p in self.task_primitives.get(name, [])}
        if len(units) == 1:
            return units.pop()
        return "mixed" if units else "?"

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunMeta:
        """Inverse of :meth:`to_dict`; unknown keys are ignored (newer writers), missing ones raise."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


class Event(NamedTuple):
    """A sparse text event: a fallback, a mechanical stop, a NaN stop..."""

    tick: int
    level: str  # "info" | "warn" | "error"
    text: str


class RunLog:
    """Per-tick buffers of a run; attributes are views sliced to the ``ticks`` rows written so far.

    Arrays (T = ticks, n joints, k tasks): ``t`` [s] (T,), ``q`` [rad] (T, n), ``qdot`` [rad/s]
    (T, n), ``err`` task error norms (T, k) in each task's unit, ``sigma_min`` [1], ``damping``
    [1], ``chi`` [1], ``tick_us`` [µs], ``solve_us`` [µs] (T,), ``status`` codes (T,) int16 with
    ``status_names[code]``, ``fallback`` (T,) bool, ``at_stop`` (T, n) bool, and the poses
    ``x1, x2, x_a, x_r`` (T, 8) unit dual quaternions, and ``margin`` (T, c): each constraint's
    smallest margin d − d_safe at the tick (``meta.constraints`` order, its unit; NaN where not
    measured). NaN in sigma_min/damping/chi means "not computed by this controller".
    """

    _ARRAYS = ("t", "q", "qdot", "err", "sigma_min", "damping", "chi", "tick_us", "solve_us",
               "status", "fallback", "at_stop", "x1", "x2", "x_a", "x_r")

    def __init__(self, meta: RunMeta, capacity: int):
        self.meta = meta
        self.events: list[Event] = []
        self.status_names: list[str] = []
        self._codes: dict[str, int] = {}
        self._i = 0
        self._alloc(max(int(capacity), 1))

    def _alloc(self, cap: int) -> None:
        n, k = len(self.meta.joint_names), len(self.meta.task_names)
        f8 = np.float64
        self._cap = cap
        self._t, self._sigma, self._damp, self._chi, self._tick, self._solve = (
            np.zeros(cap, f8) for _ in range(6))
        self._q, self._qdot = np.zeros((cap, n), f8), np.zeros((cap, n), f8)
        self._err = np.zeros((cap, k), f8)
        self._status = np.zeros(cap, np.int16)
        self._fb = np.zeros(cap, np.bool_)
        self._stop = np.zeros((cap, n), np.bool_)
        self._x1, self._x2, self._xa, self._xr = (np.zeros((cap, 8), f8) for _ in range(4))
        self._margin = np.full((cap, len(self.meta.constraints)), np.nan)

    def _grow(self) -> None:
        old = {k: v for k, v in vars(self).items() if isinstance(v, np.ndarray)}
        self._alloc(2 * self._cap)
        for k, v in old.items():
            getattr(self, k)[: len(v)] = v

    def append(self, t: float, q: np.ndarray, qdot: np.ndarray, err: np.ndarray,
               sigma_min: float, damping: float, chi: float, tick_us: float, solve_us: float,
               status: str, fallback: bool, at_stop: np.ndarray, x1: np.ndarray,
               x2: np.ndarray, x_a: np.ndarray, x_r: np.ndarray, margin: np.ndarray | None = None) -> None:
        """Write one tick into row ``ticks`` (t [s], q [rad], q̇ [rad/s], err norms, times [µs],
        constraint margins or None)."""
        i = self._i
        if i == self._cap:
            self._grow()
        self._t[i] = t
        self._q[i] = q
        self._qdot[i] = qdot
        self._err[i] = err
        self._sigma[i] = sigma_min
        self._damp[i] = damping
        self._chi[i] = chi
        self._tick[i] = tick_us
        self._solve[i] = solve_us
        code = self._codes.get(status)
        if code is None:
            code = self._register(status)
        self._status[i] = code
        self._fb[i] = fallback
        self._stop[i] = at_stop
        self._x1[i] = x1
        self._x2[i] = x2
        self._xa[i] = x_a
        self._xr[i] = x_r
        if margin is not None and self._margin.shape[1]:
            self._margin[i] = margin
        self._i = i + 1

    def _register(self, status: str) -> int:
        code = len(self.status_names)
        self.status_names.append(str(status))
        self._codes[str(status)] = code
        return code

    def event(self, tick: int, level: str, text: str) -> None:
        """Record a sparse text event at ``tick`` (level "info", "warn" or "error")."""
        if level not in EVENT_LEVELS:
            raise ValueError(f"event level must be one of {EVENT_LEVELS}, got {level!r}")
        self.events.append(Event(int(tick), level, str(text)))

    @property
    def ticks(self) -> int:
        """Number of rows written."""
        return self._i

    t = property(lambda s: s._t[: s._i], doc="[s] simulated time of each tick")
    q = property(lambda s: s._q[: s._i], doc="[rad] joint positions Θ (T, n)")
    qdot = property(lambda s: s._qdot[: s._i], doc="[rad/s] commanded joint velocities (T, n)")
    err = property(lambda s: s._err[: s._i], doc="task error norms (T, k), each in its task's unit")
    sigma_min = property(lambda s: s._sigma[: s._i], doc="[1] intrinsic σ_min of the task matrix")
    damping = property(lambda s: s._damp[: s._i], doc="[1] damping λ used at the tick")
    chi = property(lambda s: s._chi[: s._i], doc="[1] secondary-task blend χ (eq. 9–10)")
    tick_us = property(lambda s: s._tick[: s._i], doc="[µs] wall time of the whole control tick")
    solve_us = property(lambda s: s._solve[: s._i], doc="[µs] wall time of the solve alone")
    status = property(lambda s: s._status[: s._i], doc="solver status codes (index status_names)")
    fallback = property(lambda s: s._fb[: s._i], doc="True where the tick used the safe fallback")
    at_stop = property(lambda s: s._stop[: s._i], doc="True where a joint sits at a mechanical stop")
    x1 = property(lambda s: s._x1[: s._i], doc="hand 1 pose (T, 8)")
    x2 = property(lambda s: s._x2[: s._i], doc="hand 2 pose (T, 8)")
    x_a = property(lambda s: s._xa[: s._i], doc="absolute pose (T, 8)")
    x_r = property(lambda s: s._xr[: s._i], doc="relative pose x2* x1 (T, 8)")
    margin = property(lambda s: s._margin[: s._i], doc="constraint margins d − d_safe (T, c), each in its unit")

    @classmethod
    def from_arrays(cls, meta: RunMeta, arrays: dict[str, np.ndarray], status_names: list[str],
                    events: list[Event]) -> RunLog:
        """Build a complete log from whole columns (the recording reader uses this)."""
        T = len(arrays["t"])
        log = cls(meta, T)
        dst = {"t": log._t, "q": log._q, "qdot": log._qdot, "err": log._err,
               "sigma_min": log._sigma, "damping": log._damp, "chi": log._chi,
               "tick_us": log._tick, "solve_us": log._solve, "status": log._status,
               "fallback": log._fb, "at_stop": log._stop, "x1": log._x1, "x2": log._x2,
               "x_a": log._xa, "x_r": log._xr}
        for name in cls._ARRAYS:
            dst[name][:T] = arrays[name]
        if "margin" in arrays and log._margin.shape[1]:
            log._margin[:T] = arrays["margin"]
        log._i = T
        for s in status_names:
            log._register(s)
        log.events = [Event(*e) for e in events]
        return log
