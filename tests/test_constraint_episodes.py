"""The shipped constraint scenarios over many short random episodes (kinematic simulation): the QP
never lets a guarded distance fall below its bound by more than 1 mm beyond what the start
already violated, never crashes, never returns NaN; the closed form, on the same episodes,
violates them (the counts are printed: ``pytest -s``).

Starts are points of the closed form's own nominal run (where it drives into the constraint),
jittered; targets are the spec's, jittered. Episodes are short (EPISODE_TICKS), so every
scenario's test stays within seconds on a quiet machine.
"""

from __future__ import annotations

import numpy as np
import pytest

from cdtsqp.data import TASKS_DIR
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.sim.kinematic import KinematicSim
from cdtsqp.tasks.target import Target

EPISODES = 500
EPISODE_TICKS = 12  # 60 ms: the starts lie on the closed form's way through the constraints
PATH_TICKS = 600  # starts come from the first 3 s of the closed form's nominal run
TOL = 1e-3  # [m] / [rad]: the QP's allowance below the bound (beyond the start's own violation)


def _swap(step, rng, theta):
    t = np.array([0.0, 0.0, 0.297, 0.06]) + np.r_[0.0, rng.normal(0, 0.05, 3)]
    step.set_target("swap", t)


def _squeeze(step, rng, theta):
    d = rng.normal(0, 0.03, 3)
    step.set_target("grasp", Target(position=[d[0], 0.1 + d[1], d[2]], quaternion=[1, 0, 0, 0], relative=True), theta)


def _table(step, rng, theta):
    d = rng.normal(0, 0.02, 3)
    step.set_target("tray_pose", Target(position=[0.17 + d[0], d[1], 0.01 + d[2]], rpy=[0, 0, 0]), theta)


CASES = {"panda_swap": _swap, "panda_box_squeeze": _squeeze, "nao_tray_table": _table}


def _margins(cons) -> np.ndarray:
    return np.array([k.min_margin() for k in cons])


def _episode(step, sim, cons, theta0, ticks):
    """Run one episode; returns (margins at the start, smallest margins over the episode, finite)."""
    step.reset()
    theta = sim.reset(theta0)
    start, low = None, None
    for k in range(ticks + 1):
        res = step(theta)  # (the last call only measures the final configuration)
        m = _margins(cons)
        start = m if start is None else start
        low = m if low is None else np.minimum(low, m)
        if not np.all(np.isfinite(res.command.qdot)):
            return start, low, False, res.command
        if k < ticks:
            theta = sim.step(res.command.qdot, step.dt)
    return start, low, True, res.command


@pytest.mark.parametrize("name", list(CASES))
def test_qp_holds_the_constraints_where_the_closed_form_does_not(name):
    s = load_scenario(TASKS_DIR / f"{name}.yaml")
    cons = s.constraints
    assert cons and all(k.name for k in cons)
    qp_name = next(n for n, c in s.spec.controllers.items() if c.type == "qp")
    cf_name = next(n for n, c in s.spec.controllers.items() if c.type == "closed_form")
    sim = KinematicSim(s.robot)
    # the closed form's nominal run: the starts (it drives straight into the constraints)
    cf = s.control_step(cf_name)
    theta, path = sim.reset(s.theta0), []
    for _ in range(min(s.ticks, PATH_TICKS)):
        path.append(theta)
        theta = sim.step(cf(theta).command.qdot, s.dt)
    path = np.array(path)
    rng = np.random.default_rng(15)
    qp, cf = s.control_step(qp_name), s.control_step(cf_name)
    r = s.robot
    qp_bad, cf_bad, relaxed, worst = 0, 0, 0, np.inf
    for e in range(EPISODES):
        theta0 = np.clip(path[rng.integers(len(path))] + rng.normal(0, 0.02, r.n), r.q_min, r.q_max)
        seed = rng.integers(1 << 30)
        for step in (qp, cf):
            CASES[name](step, np.random.default_rng(seed), theta0)
        start, low, finite, cmd = _episode(qp, sim, cons, theta0, EPISODE_TICKS)
        assert finite, f"episode {e}: non-finite QP command ({cmd.status})"
        assert not cmd.fallback, f"episode {e}: {cmd.status}"
        slack = low - np.minimum(start, 0.0)  # below the bound beyond the start's own violation
        worst = min(worst, float(slack.min()))
        qp_bad += bool(np.any(slack < -TOL))
        start, low, finite, _ = _episode(cf, sim, cons, theta0, EPISODE_TICKS)
        cf_bad += bool(np.any(low - np.minimum(start, 0.0) < -TOL))
    print(f"\n{name}: {EPISODES} episodes of {EPISODE_TICKS} ticks: QP episodes below a bound by > 1 mm "
          f"beyond the start: {qp_bad} (worst {worst * 1e3:+.4f} mm); closed form: {cf_bad}")
    assert qp_bad == 0, worst
    assert cf_bad > EPISODES // 20  # the episodes do threaten the constraints
