"""`cdtsqp bench`: where the time of a control tick goes, per controller and per robot size.

One tick of :class:`~cdtsqp.run.runner.ControlStep`, taken apart with a timer between its stages:
``kinematics`` (Pinocchio: joint Jacobians and frame placements), ``cdts`` (the DQ poses and
Jacobians, x_r, x_a, J_r, J_a: one compiled call), ``tasks`` (every task's e and N, stacked for the
main level, secondary groups, the velocity box), ``inversion`` (the closed form's SVD and law, or
the QP's SVD, H / g and box checks), ``solver`` (inside the QP solver) and ``logging`` (RunLog.append). The loop is closed through the kinematic simulator on the robot's
shipped spec, so configurations and active sets are those of a real run. Median and p99 [µs]
over ``ticks`` ticks after ``warmup`` ticks. Sizes: NAO (10 joints, tasks/nao_tray.yaml), the
dual Panda (14, tasks/panda_box.yaml) and synthetic dual chains of 2×5 … 2×25 joints; or, with
:func:`run_spec_bench` (``cdtsqp bench SPEC``), the controllers of any spec as it writes them.
"""

from __future__ import annotations

import gc
import os
import resource
import tempfile
import time
import tracemalloc
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml

from cdtsqp.analysis.bench_moving import time_moving_target
from cdtsqp.control.config import parse_config
from cdtsqp.data import TASKS_DIR
from cdtsqp.errors import InputError
from cdtsqp.robot.kinematics import pinocchio_terms
from cdtsqp.run.runlog import RunLog
from cdtsqp.run.runner import run_meta
from cdtsqp.scenario.scenario import Scenario, build_scenario, load_scenario
from cdtsqp.scenario.spec import Spec
from cdtsqp.sim import make_simulator

ROBOTS = {"nao": "nao_tray.yaml", "panda": "panda_box.yaml"}
STAGES = ("kinematics", "cdts", "tasks", "inversion", "solver", "logging")
CHAIN_SIZES = (5, 10, 15, 20, 25)  # joints per arm of the synthetic dual chains
QP_SOLVERS = ("daqp", "quadprog", "proxqp", "piqp", "osqp", "clarabel")


def _stat(us: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(us)), "p99": float(np.percentile(us, 99))}


@dataclass
class Case:
    """Timing of one controller on one robot: per-stage and total median / p99 [µs]."""

    robot: str
    n: int
    controller: str
    stages: dict[str, dict[str, float]]
    total: dict[str, float]  # sum of the stages (instrumented loop, logging included)
    ticks: int
    fallbacks: int
    control_step: dict[str, float] = field(default_factory=dict)  # the real ControlStep call, Θ → q̇ [µs]
    solver_share: float = 0.0  # time inside the QP solver / time of the tick (logging excluded), all ticks  [1]


@dataclass
class BenchResult:
    ticks: int
    warmup: int
    cases: list[Case] = field(default_factory=list)
    scaling: list[Case] = field(default_factory=list)
    memory: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0
    machine: dict[str, Any] = field(default_factory=dict)
    trajectory: list[dict[str, Any]] = field(default_factory=list)  # analysis/bench_moving.py
    constraints: dict[str, Any] = field(default_factory=dict)  # analysis/bench_constraints.py (dual Panda)
    specs: list[str] = field(default_factory=list)  # run_spec_bench: the spec files timed (else the shipped cases)

    def to_dict(self) -> dict[str, Any]:
        return {"ticks": self.ticks, "warmup": self.warmup, "seconds": self.seconds, "stages": list(STAGES),
                "cases": [asdict(c) for c in self.cases], "scaling": [asdict(c) for c in self.scaling],
                "memory": self.memory, "machine": self.machine, "trajectory": self.trajectory,
                "constraints": self.constraints, "specs": self.specs}


def cpu_model() -> str:
    """The CPU's model name (Linux), or the platform's processor string."""
    import platform

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def yardstick_us(reps: int = 2000) -> float:
    """Median time [µs] of LAPACK's SVD (``inversions.svd``) of one fixed 13×10 matrix: a fixed
    workload that says how fast this machine is, so ticks from different machines compare as ratios."""
    from cdtsqp.control.inversions import svd

    N = np.random.default_rng(0).standard_normal((13, 10))
    ts = np.empty(reps)
    for i in range(reps):
        t = time.perf_counter_ns()
        svd(N)
        ts[i] = time.perf_counter_ns() - t
    return float(np.median(ts)) * 1e-3


def machine() -> dict[str, Any]:
    """What the numbers depend on: CPU, load average (other processes share it), versions, and
    the yardstick (:func:`yardstick_us`)."""
    import platform

    return {"cpus": os.cpu_count(), "cpu": cpu_model(), "load_average_1min": os.getloadavg()[0],
            "python": platform.python_version(), "numpy": np.__version__, "platform": platform.platform(),
            "yardstick_svd_13x10_us": yardstick_us()}


def controller_cases(scenario: Scenario, solvers: tuple[str, ...] = QP_SOLVERS) -> dict[str, dict]:
    """The configs timed on a scenario: closed-form SRI and DLS, QP-SRI as shipped (the solver is
    skipped on ticks whose box is inactive), and QP-SRI with every tick solved on each of ``solvers``."""
    strict = "strict" if any(t.priority == 2 for t in scenario.tasks) else "soft"
    out = {"closed_form sri": {"type": "closed_form", "inversion": "sri"},
           "closed_form dls": {"type": "closed_form", "inversion": "dls", "lambda": 1e-2},
           "qp sri (default)": {"type": "qp", "damping": "sri", "priority": strict}}
    for s in solvers:
        out[f"qp sri {s}"] = {"type": "qp", "damping": "sri", "solver": s, "priority": strict, "shortcut": False}
    return out


def time_ticks(scenario: Scenario, name: str, ticks: int, warmup: int) -> tuple[np.ndarray, int]:
    """Closed-loop ticks on the kinematic simulator; per tick the µs of each STAGE, (ticks, 6)."""
    step = scenario.control_step(name)
    sim = make_simulator(scenario.robot, {"type": "kinematic"})
    log = RunLog(run_meta(scenario, name, sim.name), warmup + ticks)
    robot, dt = scenario.robot, scenario.dt
    clock = time.perf_counter_ns
    out = np.empty((warmup + ticks, len(STAGES)))
    theta = sim.reset(scenario.theta0)
    fallbacks = 0
    gc.collect()
    for k in range(warmup + ticks):
        t0 = clock()
        pin_out = pinocchio_terms(robot, theta)
        t1 = clock()
        c = step.tracker.from_pinocchio(*pin_out)  # (ControlStep: tracker.track = these two calls)
        t2 = clock()
        problem, err = step.problem(c, theta)
        t3 = clock()
        cmd = step.controller.compute(problem)
        step.time += dt  # (as ControlStep.__call__ does: moving targets advance)
        t4 = clock()
        log.append(k * dt, theta, cmd.qdot, err, cmd.sigma_min, cmd.damping, problem.chi, 0.0,
                   cmd.solve_us, cmd.status, cmd.fallback, sim.at_stop, c.x1, c.x2, c.x_a, c.x_r)
        t5 = clock()
        solve_ns = cmd.solve_us * 1e3
        out[k] = np.array([t1 - t0, t2 - t1, t3 - t2, t4 - t3 - solve_ns, solve_ns, t5 - t4]) * 1e-3
        fallbacks += bool(cmd.fallback) and k >= warmup
        theta = sim.step(cmd.qdot, dt)
    return out[warmup:], fallbacks


def bench_case(scenario: Scenario, label: str, config: dict | None, ticks: int, warmup: int, robot: str,
               name: str | None = None) -> Case:
    """Time one controller config on a scenario (added to the spec's controllers as ``label``), or,
    with ``config`` None, the spec's own controller ``name`` (reported as ``label``)."""
    if config is not None:
        scenario.spec.controllers[label] = parse_config(config)
    name = label if config is not None else name
    st, fb = time_ticks(scenario, name, ticks, warmup)
    stages = {s: _stat(st[:, i]) for i, s in enumerate(STAGES)}
    tick = st[:, :STAGES.index("logging")]  # Pinocchio … solver: the tick without logging
    share = float(st[:, STAGES.index("solver")].sum() / tick.sum())
    return Case(robot, scenario.robot.n, label, stages, _stat(st.sum(axis=1)), ticks, fb,
                _stat(time_control_step(scenario, name, ticks, warmup)), share)


def time_control_step(scenario: Scenario, name: str, ticks: int, warmup: int) -> np.ndarray:
    """µs of each ``ControlStep`` call (what ``run`` records as the tick), closed loop, no logging."""
    step = scenario.control_step(name)
    sim = make_simulator(scenario.robot, {"type": "kinematic"})
    theta = sim.reset(scenario.theta0)
    clock, dt = time.perf_counter_ns, scenario.dt
    out = np.empty(warmup + ticks)
    gc.collect()
    for k in range(warmup + ticks):
        t0 = clock()
        res = step(theta)
        out[k] = (clock() - t0) * 1e-3
        theta = sim.step(res.command.qdot, dt)
    return out[warmup:]


# ------------------------------------------------------------------------------ synthetic chains

_AXES = ("0 0 1", "0 1 0", "1 0 0")


def _chain_xml(k: int, side: str, y: float) -> str:
    ell = 0.6 / k  # [m] link length: every chain is 0.6 m long
    body, close = [], []
    for i in range(k):
        pos = "0 0 0" if i == 0 else f"{ell:.6f} 0 0"
        body.append(f'<body name="{side}{i}" pos="{pos}">'
                    f'<joint name="{side}_j{i}" axis="{_AXES[i % 3]}" range="-2.5 2.5"/>'
                    f'<inertial pos="{ell / 2:.6f} 0 0" mass="0.2" diaginertia="1e-3 1e-3 1e-3"/>'
                    f'<geom type="capsule" fromto="0 0 0 {ell:.6f} 0 0" size="0.015" mass="0"/>')
        close.append("</body>")
    tip = f'<site name="{side}_tool" pos="{ell:.6f} 0 0"/>'
    return (f'<body name="{side}_base" pos="0 {y} 0">'
            '<inertial pos="0 0 0" mass="0.001" diaginertia="1e-6 1e-6 1e-6"/>' + "".join(body)) + tip + "".join(close) + "</body>"


def synthetic_robot(k: int, directory: Path) -> Path:
    """MJCF + descriptor of two k-joint chains 0.4 m apart (axes z, y, x repeating); the descriptor path."""
    xml = ('<mujoco model="chains"><compiler angle="radian" autolimits="true" inertiafromgeom="false"/>'
           '<worldbody><body name="root" pos="0 0 0">'
           '<inertial pos="0 0 0" mass="0.001" diaginertia="1e-6 1e-6 1e-6"/>'
           + _chain_xml(k, "a", -0.2) + _chain_xml(k, "b", 0.2) + "</body></worldbody></mujoco>")
    (directory / f"chains{k}.xml").write_text(xml)
    joints = {s: [f"{s}_j{i}" for i in range(k)] for s in "ab"}
    home = [0.25 * (-1) ** i + 0.1 for i in range(k)] + [-(0.25 * (-1) ** i + 0.1) for i in range(k)]
    desc = {"name": f"chains_2x{k}", "model": f"chains{k}.xml",
            "arms": [{"name": s, "joints": joints[s], "end_effector": f"{s}_tool"} for s in "ab"],
            "home": home, "limits": {"velocity": {j: 3.0 for s in "ab" for j in joints[s]}}}
    path = directory / f"chains{k}.yaml"
    path.write_text(yaml.safe_dump(desc))
    return path


def synthetic_scenario(k: int, directory: Path) -> Scenario:
    """Keep the grasp (relative pose), move the pair (absolute pose), posture in the null space."""
    robot = synthetic_robot(k, directory)
    spec = Spec.model_validate({
        "name": f"chains_2x{k}", "robot": str(robot), "dt": 0.005, "duration": 10.0, "initial": "home",
        "tasks": [
            {"name": "grasp", "primitive": "relative_pose", "gain": 1.0,
             "target": {"position": [0, 0, 0], "quaternion": [1, 0, 0, 0], "relative": True}},
            {"name": "move", "primitive": "absolute_pose", "gain": 1.0,
             "target": {"position": [0.03, 0.0, 0.05], "rpy": [0, 0, 0.1], "relative": True}},
            {"name": "posture", "primitive": "posture", "gain": 0.5, "priority": 2,
             "target": {"joints": "home"}}],
        "controllers": {"cf-sri": {"type": "closed_form", "inversion": "sri"}}})
    return build_scenario(spec, directory / "chains.yaml")


# ------------------------------------------------------------------------------ the whole bench


def resolve_robots(names: list[str] | None) -> list[str]:
    names = names or list(ROBOTS)
    for n in names:
        if n not in ROBOTS:
            raise InputError("--robot", "", f"one of {', '.join(ROBOTS)}", repr(n))
    return list(dict.fromkeys(names))


def resolve_solvers(names: list[str] | None) -> tuple[str, ...]:
    from cdtsqp.control.solvers import available_solvers

    names = names or list(QP_SOLVERS)
    known = available_solvers()
    for n in names:
        if n not in known:
            raise InputError("--solver", "", f"one of {', '.join(known)}", repr(n))
    return tuple(dict.fromkeys(names))


def run_spec_bench(specs: list[Path | str], controllers: list[str] | None = None, ticks: int = 2000,
                   warmup: int = 200, on_case: Callable[[str], None] | None = None) -> BenchResult:
    """The stage breakdown of each spec's controllers as the spec writes them (``controllers``:
    these names only, each of which every spec must have), closed loop on the kinematic simulator
    from the spec's start; cases are labelled ``SPEC · CONTROLLER``. InputError: a spec that does
    not load, or a controller it does not have (naming the file and its controllers)."""
    t0 = time.perf_counter()
    scenarios = [load_scenario(Path(p)) for p in specs]  # (every spec checked before any is timed)
    for sc in scenarios:
        missing = [c for c in controllers or () if c not in sc.spec.controllers]
        if missing:
            raise InputError(str(sc.path), "controllers", f"one of its controllers: {', '.join(sc.spec.controllers)}",
                             f"--controller {', '.join(map(repr, missing))}")
    res = BenchResult(ticks, warmup, machine={"before": machine()}, specs=[str(sc.path) for sc in scenarios])
    for sc in scenarios:
        for name in controllers or list(sc.spec.controllers):
            label = f"{sc.name} · {name}"
            if on_case:
                on_case(label)
            res.cases.append(bench_case(sc, label, None, ticks, warmup, sc.robot.name, name=name))
    res.seconds = time.perf_counter() - t0
    res.machine["load_average_1min_after"] = os.getloadavg()[0]
    return res


def _memory(ticks: int) -> dict[str, float]:
    """Peak resident memory of the process, and the Python allocation peak of one QP run."""
    from cdtsqp.run.runner import run

    s = load_scenario(TASKS_DIR / ROBOTS["nao"])
    s.spec.controllers["qp"] = parse_config({"type": "qp", "damping": "sri"})
    s.ticks = ticks
    tracemalloc.start()
    run(s, "qp")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"max_rss_mb": rss_kb / 1024.0, "python_peak_one_run_mb": peak / 2**20, "one_run_ticks": s.ticks}


def run_bench(robots: list[str], ticks: int = 2000, warmup: int = 200, scaling: bool = True,
              solvers: tuple[str, ...] = QP_SOLVERS, on_case: Callable[[str], None] | None = None) -> BenchResult:
    """Every case for ``robots``, then (``scaling``) SRI closed form and QP-SRI/daqp on the chains."""
    t0 = time.perf_counter()
    res = BenchResult(ticks, warmup, machine={"before": machine()})
    for rb in robots:
        s = load_scenario(TASKS_DIR / ROBOTS[rb])
        for label, cfg in controller_cases(s, solvers).items():
            if on_case:
                on_case(f"{rb} · {label}")
            res.cases.append(bench_case(s, label, cfg, ticks, warmup, s.robot.name))
        for label in ("closed_form sri", "qp sri (default)"):  # a moving target against the constant one
            if on_case:
                on_case(f"{rb} · {label} · trajectory target")
            res.trajectory.append(time_moving_target(s, label, ticks, warmup))
    if "panda" in robots:  # the tick with collision constraints (analysis/bench_constraints.py)
        from cdtsqp.analysis.bench_constraints import constraint_bench

        if on_case:
            on_case("panda · qp with arm–arm capsule constraints")
        res.constraints = constraint_bench(ticks, warmup)
    if scaling:
        with tempfile.TemporaryDirectory(prefix="cdtsqp-chains-") as tmp:
            for k in CHAIN_SIZES:
                s = synthetic_scenario(k, Path(tmp))
                for label in ("closed_form sri", "qp sri daqp"):
                    if on_case:
                        on_case(f"2×{k} chains · {label}")
                    res.scaling.append(bench_case(s, label, controller_cases(s)[label], ticks, warmup,
                                                  s.robot.name))
    res.memory = _memory(ticks)
    res.seconds = time.perf_counter() - t0
    res.machine["load_average_1min_after"] = os.getloadavg()[0]
    return res
