"""`cdtsqp bench`: the tick with a moving (trajectory) target against the constant-target tick
(docs/design.md §4.1).

The robot's shipped spec, its first absolute pose or translation task moving on a circle
(radius 2 cm, period 2 s, through its target) with the feed-forward on. A closed-loop run of the
moving step gives the configurations Θ_k; then a step with the constant target and one with the
moving target are timed on the same Θ_k, interleaved tick by tick, so both see the same
configurations (the same SVD work) and the same machine load (which goes first alternates): the difference is the cost of the
moving target itself (evaluating h_des(t), ḣ_des(t), their maps and the feed-forward, inside the
level's compiled call).
"""

from __future__ import annotations

import gc
import time
from typing import Any

import numpy as np

from cdtsqp.control.step import ControlStep
from cdtsqp.scenario.scenario import Scenario
from cdtsqp.sim import make_simulator
from cdtsqp.tasks.base import Task
from cdtsqp.tasks.trajectory import Circle

RADIUS, PERIOD = 0.02, 2.0  # [m], [s]


def moving_tasks(tasks: list[Task]) -> list[Task]:
    """The tasks with the first absolute pose or translation on a circle through its target."""
    out = list(tasks)
    for i, t in enumerate(out):
        prim = getattr(t, "primitive", None)
        if prim is not None and prim.name in ("absolute_pose", "absolute_translation"):
            new = t.with_coefficients(t.target)
            new.trajectory = Circle(prim.kind, t.target, RADIUS, PERIOD)
            out[i] = new
            return out
    raise ValueError("no absolute pose or translation task to move")


def _step(scenario: Scenario, name: str, tasks: list[Task]) -> ControlStep:
    """The spec's step for controller ``name``, driving ``tasks`` (same names and priorities)."""
    step = scenario.control_step(name)
    step.tasks[:] = tasks
    return step


def time_moving_target(scenario: Scenario, name: str, ticks: int, warmup: int) -> dict[str, Any]:
    """Median and p99 [µs] of the ControlStep call with the constant and with the moving target
    on the same configurations, and their ratio of medians."""
    moving = moving_tasks(list(scenario.tasks))
    sim = make_simulator(scenario.robot, {"type": "kinematic"})
    theta, dt = sim.reset(scenario.theta0), scenario.dt
    path = []
    drive = _step(scenario, name, moving)
    for _ in range(warmup + ticks):
        path.append(theta)
        theta = sim.step(drive(theta).command.qdot, dt)
    const, move = _step(scenario, name, list(scenario.tasks)), _step(scenario, name, moving)
    clock = time.perf_counter_ns
    out = np.empty((len(path), 2))
    gc.collect()
    for k, q in enumerate(path):  # alternate which goes first: the second call finds warmer caches
        first, second = (const, move) if k % 2 == 0 else (move, const)
        t0 = clock()
        first(q)
        t1 = clock()
        second(q)
        t2 = clock()
        out[k] = (t1 - t0, t2 - t1) if k % 2 == 0 else (t2 - t1, t1 - t0)
    out = out[warmup:] * 1e-3
    med = np.median(out, axis=0)
    return {"robot": scenario.robot.name, "controller": name, "ticks": ticks,
            "constant": {"median": float(med[0]), "p99": float(np.percentile(out[:, 0], 99))},
            "moving": {"median": float(med[1]), "p99": float(np.percentile(out[:, 1], 99))},
            "ratio": float(med[1] / med[0])}
