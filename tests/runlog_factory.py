"""Synthetic but consistent run logs for the run-log, summary and recording tests.

Joints sweep sinusoids inside their limits (one joint is pushed past its upper limit and sits at
its stop for a while), task errors decay exponentially, the poses are unit dual quaternions with
``x_r = x2* x1`` exactly, one tick falls back after a solver failure, χ is "not computed" (NaN).
"""

from __future__ import annotations

import numpy as np

from cdtsqp import dq
from cdtsqp.run.runlog import RunLog, RunMeta


def make_meta(n: int = 4, k: int = 2, dt: float = 0.005, **kw) -> RunMeta:
    joints = tuple(f"j{i}" for i in range(n))
    tasks = ("absolute pose", "rel/translation", "distance", "posture")[:k] + tuple(
        f"task{i}" for i in range(4, k))
    prims = ["absolute_pose", "relative_translation", "relative_distance", "joint_posture"]
    targets = {tasks[0]: list(dq.from_rt(np.array([1.0, 0, 0, 0]), np.array([0.2, 0, 0.1])))}
    if k > 1:
        targets[tasks[1]] = [0.0, 0.0, 0.2, 0.0]
    args = dict(
        spec_name="tray", spec_path="tasks/tray.yaml", controller="qp-sri",
        controller_config={"solver": "daqp", "beta": 1e-4}, robot="toy",
        descriptor_path="robots/toy.yaml", model_path="", joint_names=joints, task_names=tasks,
        tolerances={t: 1e-3 * (i + 1) for i, t in enumerate(tasks)}, dt=dt, duration=10.0,
        simulator="kinematic", q_min=np.full(n, -1.0), q_max=np.full(n, 1.0),
        v_max=np.full(n, 2.0), targets=targets,
        task_primitives={t: [prims[i % 4]] for i, t in enumerate(tasks)})
    args.update(kw)
    return RunMeta(**args)


def hand_poses(t: float, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Two hands turning slowly about z, 0.2 m apart along y."""
    r1 = dq.quat_axis_angle(np.array([0.0, 0.0, 1.0]), 0.3 * t)
    r2 = dq.quat_axis_angle(np.array([1.0, 0.0, 1.0]), -0.2 * t + offset)
    x1 = dq.from_rt(r1, np.array([0.2, 0.1 + 0.01 * t, 0.1]))
    x2 = dq.from_rt(r2, np.array([0.2, -0.1, 0.1 + 0.02 * t]))
    return x1, x2


def make_log(T: int = 400, n: int = 4, k: int = 2, capacity: int | None = None,
             meta: RunMeta | None = None, seed: int = 0) -> RunLog:
    meta = meta or make_meta(n, k)
    n, k = len(meta.joint_names), len(meta.task_names)
    rng = np.random.default_rng(seed)
    log = RunLog(meta, capacity if capacity is not None else T)
    dt = meta.dt
    phase = np.arange(n)
    rates = 5.0 + np.arange(k)  # [1/s]: converged after about 1.3 s
    for i in range(T):
        t = i * dt
        q = 0.8 * np.sin(t + phase)
        qdot = 0.8 * np.cos(t + phase)
        at_stop = np.zeros(n, bool)
        if 100 <= i < 150:  # joint 0 pushed onto its upper stop, slightly past it, command outward
            q[0], qdot[0], at_stop[0] = 1.0 + 1e-3, 0.1, True
        err = 0.5 * np.exp(-rates * t) * (1 + 0.01 * rng.standard_normal(k))
        x1, x2 = hand_poses(t, 0.1)
        x_r = dq.mul(dq.conj(x2), x1)
        failed = i == 200
        log.append(t, q, qdot, err, 0.05 + 0.01 * np.cos(t), 0.02 * (1 + np.sin(t)), np.nan,
                   50.0 + 5 * rng.random(), 20.0 + 2 * rng.random(),
                   "max_iter" if failed else "ok", failed, at_stop, x1, x2,
                   dq.mul(x2, dq.pow(x_r, 0.5)), x_r)
        if failed:
            log.event(i, "warn", "solver max_iter: fallback to zero velocity")
        if i == 100:
            log.event(i, "info", "j0 reached its upper stop")
            log.event(i, "info", "second event at the same tick")
    return log
