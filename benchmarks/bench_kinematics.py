"""Per-tick cost of kinematics + CDTS (and of the tray task terms) on NAO H25 and the dual Panda.

Run: ``python benchmarks/bench_kinematics.py [--ticks 5000] [--warmup 500] [--robots nao_h25 panda_dual]
[--json]``. From code: ``bench_kinematics(...) -> dict`` (what ``cdtsqp bench`` reports).

One tick is what every control tick computes before its tasks: x1, x2, J1, J2 from Pinocchio,
x_r, J_r, x_a and the exact J_a. ``ControlStep`` runs it as ``CdtsTracker.track`` (Pinocchio, then
one compiled call for the DQ poses and the CDTS); the modular API is ``arm_poses`` followed by
``CdtsTracker.update`` (two compiled calls, the same numbers). The configurations follow a seeded
random walk inside the joint limits (``--step`` rad per joint and tick), so the branch tracking
sees new data at every tick. After ``--warmup`` ticks, the measurements take turns at every
configuration (each with its own ``CdtsTracker``, so a burst of load on the machine hits them
alike) and give, as median and p99 [µs]:

- ``tick``: ``track`` alone (the issue's bound: ≤ 40 µs median on NAO);
- ``tick_modular``: ``update(arm_poses(...))``;
- ``tick_with_tasks``: ``track`` plus the four tray tasks' ``terms`` (absolute translation,
  relative orientation, absolute orientation, relative distance), one by one in Python;
- ``tick_with_level``: ``track`` plus the same four tasks as one compiled level
  (``cdtsqp.tasks.kernel.LevelKernel``, what ``ControlStep`` runs);
- ``split``: a timer between the stages of one ``track``: ``pinocchio``
  (``kinematics.pinocchio_terms``: computeJointJacobians, updateFramePlacements, 2 ×
  getFrameJacobian, 2 × SE3ToXYZQUAT), ``dq_cdts`` (``CdtsTracker.from_pinocchio``: the DQ poses
  and Jacobians and the CDTS), then each task's ``terms`` alone.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence

import numpy as np
from rich.console import Console
from rich.table import Table

from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.cdts.space import CdtsTracker, cdts
from cdtsqp.robot.kinematics import arm_poses, pinocchio_terms
from cdtsqp.robot.model import load_robot
from cdtsqp.tasks.kernel import LevelKernel
from cdtsqp.tasks.primitive import PrimitiveTask

ROBOTS = ("nao_h25", "panda_dual")
TRAY = ("absolute_translation", "relative_orientation", "absolute_orientation", "relative_distance")
TARGET_US = 40.0  # [µs] median tick on NAO (issue 2, "Speed")


def random_walk(robot, count: int, step: float, seed: int) -> np.ndarray:
    """``count`` configurations (count × n) [rad]: from home, ±N(0, step²) per tick, clipped to the limits."""
    rng = np.random.default_rng(seed)
    walk = np.empty((count, robot.n))
    theta = robot.q_home.copy()
    for k in range(count):
        theta = np.clip(theta + rng.normal(0.0, step, robot.n), robot.q_min, robot.q_max)
        walk[k] = theta
    return walk


def tray_tasks(robot, theta: np.ndarray) -> list[PrimitiveTask]:
    """The four tray tasks, their targets read from the CDTS at ``theta``."""
    c = cdts(arm_poses(robot, theta))
    return [PrimitiveTask(name, PRIMITIVES[name](), PRIMITIVES[name]().value(c), gain=0.4) for name in TRAY]


def _stats(ns: np.ndarray) -> dict:
    us = np.asarray(ns, dtype=float) * 1e-3
    return {"median": float(np.median(us)), "p99": float(np.percentile(us, 99))}


def _walk(robot, walk: np.ndarray, tasks) -> np.ndarray:
    """Per tick [ns]: [tick, tick modular, tick with tasks, tick with level, pinocchio, dq_cdts,
    task 1, …, task m] (each measurement with its own tracker, taking turns at every configuration)."""
    clock = time.perf_counter_ns
    fused, modular, full, level, split = (CdtsTracker() for _ in range(5))
    kernel = LevelKernel.build(tasks, robot.n, weighted=False)
    out = np.empty((len(walk), 6 + len(tasks)), dtype=np.int64)
    for k, theta in enumerate(walk):
        t = [clock()]
        c = fused.track(robot, theta)
        c.x_a, c.J_a
        t.append(clock())
        c = modular.update(arm_poses(robot, theta))
        c.x_a, c.J_a
        t.append(clock())
        c = full.track(robot, theta)
        for task in tasks:
            task.terms(c, theta)
        t.append(clock())
        c = level.track(robot, theta)
        kernel(c.tick, theta)
        t.append(clock())
        pin_out = pinocchio_terms(robot, theta)
        t.append(clock())
        c = split.from_pinocchio(*pin_out)
        t.append(clock())
        for task in tasks:
            task.terms(c, theta)
            t.append(clock())
        out[k] = np.diff(t)
    return out


def bench_robot(name: str, ticks: int = 5000, warmup: int = 500, step: float = 0.02, seed: int = 0) -> dict:
    """Timings [µs] of one robot (see the module docstring for what each figure covers)."""
    robot = load_robot(name)
    walk = random_walk(robot, warmup + ticks, step, seed)
    tasks = tray_tasks(robot, walk[0])
    _walk(robot, walk[:warmup], tasks)
    s = _walk(robot, walk[warmup:], tasks)
    return {
        "n": robot.n,
        "tick": _stats(s[:, 0]),
        "tick_modular": _stats(s[:, 1]),
        "tick_with_tasks": _stats(s[:, 2]),
        "tick_with_level": _stats(s[:, 3]),
        "split": {
            "pinocchio": _stats(s[:, 4]),
            "dq_cdts": _stats(s[:, 5]),
            "tasks": _stats(s[:, 6:].sum(axis=1)),
        },
        "tasks": {task.name: _stats(s[:, 6 + i]) for i, task in enumerate(tasks)},
    }


def bench_kinematics(robots: Sequence[str] = ROBOTS, ticks: int = 5000, warmup: int = 500,
                     step: float = 0.02, seed: int = 0) -> dict:
    """Per-tick timings of kinematics + CDTS (+ tray tasks) for each robot, as a JSON-ready dict.

    ``{"ticks", "warmup", "step_rad", "seed", "target_us", "robots": {name: {"n", "tick",
    "tick_modular", "tick_with_tasks", "tick_with_level", "split": {"pinocchio", "dq_cdts", "tasks"},
    "tasks": {task: …}}}}``, every leaf ``{"median": µs, "p99": µs}``.
    """
    if ticks < 1 or warmup < 0:
        raise ValueError("bench_kinematics: ticks ≥ 1 and warmup ≥ 0")
    return {"ticks": ticks, "warmup": warmup, "step_rad": step, "seed": seed, "target_us": TARGET_US,
            "robots": {name: bench_robot(name, ticks, warmup, step, seed) for name in robots}}


def table(result: dict) -> Table:
    """The result as a rich table: one block of rows per robot."""
    t = Table(title=f"kinematics + CDTS per tick ({result['ticks']} ticks after {result['warmup']} warm-up, "
                    f"random walk {result['step_rad']:g} rad)",
              caption="tick = x1 x2 J1 J2 x_r J_r x_a J_a; split measured in the same ticks")
    for col, just in (("robot", "left"), ("stage", "left"), ("median [µs]", "right"), ("p99 [µs]", "right")):
        t.add_column(col, justify=just)
    for name, r in result["robots"].items():
        rows = [("tick (CdtsTracker.track)", r["tick"]), ("tick (arm_poses + update)", r["tick_modular"]),
                ("tick + tray tasks (Python terms)", r["tick_with_tasks"]),
                ("tick + tray level (compiled)", r["tick_with_level"]),
                ("  Pinocchio", r["split"]["pinocchio"]), ("  DQ + CDTS", r["split"]["dq_cdts"]),
                ("  tasks (Python terms)", r["split"]["tasks"])]
        rows += [(f"    {task}", v) for task, v in r["tasks"].items()]
        for i, (stage, v) in enumerate(rows):
            t.add_row(f"{name} (n={r['n']})" if i == 0 else "", stage, f"{v['median']:.1f}", f"{v['p99']:.1f}",
                      end_section=i == len(rows) - 1)
    return t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=5000)
    parser.add_argument("--warmup", type=int, default=500)
    parser.add_argument("--step", type=float, default=0.02, help="random-walk step per joint and tick [rad]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS))
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    args = parser.parse_args()
    result = bench_kinematics(args.robots, args.ticks, args.warmup, args.step, args.seed)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    Console().print(table(result))


if __name__ == "__main__":
    main()
