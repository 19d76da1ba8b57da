"""The compiled strict path (cdtsqp/control/strict_kernel.py) against the Python reference.

Laws (8)–(10) and gradient projection, every inversion, own or fixed secondary inverse, one and
two secondary tasks, on the shipped scenarios' own task levels at random configurations within
the joint limits (each one a jump, then a few small steps so the warm seeds are exercised): the
compiled command equals the reference's to 1e-10 (relative to the command's size).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cdtsqp.control.closed_form import ClosedFormController
from cdtsqp.control.config import ClosedFormConfig, QpConfig
from cdtsqp.control.qp import QpController
from cdtsqp.control.step import ControlStep
from cdtsqp.limits.velocity_box import VelocityBox
from cdtsqp.scenario.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
INVERSIONS = {
    "pinv": {"inversion": "pinv"},
    "tsvd": {"inversion": "tsvd", "threshold": 1e-2},
    "dls": {"inversion": "dls", "lambda": 1e-3},
    "sri": {"inversion": "sri", "lambda_max": 1e-2, "mu": 1e-2, "beta": 1e-4},
}
CONFIGS = 12  # random configurations per case (each followed by STEPS small moves)
STEPS = 3


def _pair(sc, tasks, cfg: dict) -> tuple[ControlStep, ControlStep]:
    """Two steps on the same tasks: the compiled controller and the reference."""
    config = ClosedFormConfig.model_validate({"type": "closed_form", **cfg})
    fast = ClosedFormController("fast", config)
    ref = ClosedFormController("ref", config, reference=True)
    mk = lambda c: ControlStep(sc.robot, list(tasks), c, sc.dt, chi=sc.chi, groups=sc.groups)  # noqa: E731
    return mk(fast), mk(ref)


def _compare(sc, tasks, cfg: dict, seed: int) -> int:
    """Max relative difference over the episode; returns how many ticks were compared."""
    fast, ref = _pair(sc, tasks, cfg)
    rng = np.random.default_rng(seed)
    lo, hi = sc.robot.q_min, sc.robot.q_max
    ticks = 0
    for _ in range(CONFIGS):
        theta = lo + (hi - lo) * rng.uniform(0.05, 0.95, lo.shape[0])
        for _ in range(STEPS):
            a, b = fast(theta).command, ref(theta).command
            assert a.status == b.status == "ok" and not a.fallback
            scale = max(1.0, float(np.abs(b.qdot).max()))
            assert float(np.abs(a.qdot - b.qdot).max()) <= 1e-10 * scale
            assert a.sigma_min == pytest.approx(b.sigma_min, rel=1e-10, abs=1e-14)
            assert a.damping == pytest.approx(b.damping, rel=1e-8, abs=1e-14)
            theta = np.clip(theta + 1e-3 * rng.standard_normal(theta.shape[0]), lo, hi)
            ticks += 1
    # the kernel answered (no silent use of the reference on the fast side)
    assert fast.controller._svd.fallbacks == 0 and fast.controller.compiled_ticks == ticks
    return ticks


@pytest.fixture(scope="module")
def nao():
    return load_scenario(ROOT / "tasks" / "nao_tray_priority.yaml")


@pytest.fixture(scope="module")
def panda():
    return load_scenario(ROOT / "tasks" / "panda_box.yaml")


@pytest.mark.parametrize("inversion", list(INVERSIONS))
@pytest.mark.parametrize("null_space", ["law8", "gradient"])
def test_two_secondary_tasks_blended_by_chi(nao, inversion, null_space):
    """nao_tray_priority: joint limits and the orientation group, χ of eq. (9) from Θ; wide main level."""
    _compare(nao, nao.tasks, {**INVERSIONS[inversion], "null_space": null_space}, seed=1)


@pytest.mark.parametrize("inversion", list(INVERSIONS))
def test_fixed_secondary_inverse(nao, inversion):
    _compare(nao, nao.tasks, {**INVERSIONS[inversion], "secondary_inversion": "dls", "secondary_lambda": 1e-2}, seed=2)


@pytest.mark.parametrize("inversion", list(INVERSIONS))
def test_one_secondary_task_law8(nao, inversion):
    """Only the orientation group below the main task: law (8) with an 8-row secondary task."""
    tasks = [t for t in nao.tasks if t.name != "joint_limits"]
    _compare(nao, tasks, INVERSIONS[inversion], seed=3)


@pytest.mark.parametrize("inversion", list(INVERSIONS))
@pytest.mark.parametrize("null_space", ["law8", "gradient"])
def test_panda_posture_secondary(panda, inversion, null_space):
    """panda_box: a tall main level (16×14) and the 14-row posture in its 2 free directions."""
    _compare(panda, panda.tasks, {**INVERSIONS[inversion], "null_space": null_space}, seed=4)


def test_fig4_style_posture_gradient():
    """fig4_physical's tasks (tsvd main level, posture toward the centres by gradient projection)."""
    sc = load_scenario(ROOT / "tasks" / "paper" / "fig4_physical.yaml")
    for name, cfg in sc.spec.controllers.items():
        _compare(sc, sc.tasks, {**cfg.model_dump(by_alias=True), "null_space": "gradient"}, seed=5)


# ---------------------------------------------------------------------------- the strict QP
QP = {
    "sri": {"damping": "sri", "lambda_max": 1e-2, "mu": 1e-2, "beta": 1e-4},
    "sri-beta0": {"damping": "sri", "lambda_max": 1e-2, "mu": 1e-2, "beta": 0.0},
    "dls": {"damping": "dls", "lambda": 1e-3},
    "none": {"damping": "none"},
}


def _compare_qp(sc, cfg: dict, seed: int, tol: float, v_scale: float = 1.0) -> tuple[int, int, int]:
    """Strict QP, compiled (shortcut or active set, both levels) vs the solver path, at random Θ
    (small steps after each jump), the velocity limits scaled by ``v_scale`` (small: more bounds
    active). Returns (ticks, ticks the shortcut took, ticks the compiled active set took)."""
    config = QpConfig.model_validate({"type": "qp", "priority": "strict", **cfg})
    fast, ref = QpController("fast", config), QpController("ref", config, reference=True)
    mk = lambda c: ControlStep(sc.robot, list(sc.tasks), c, sc.dt, chi=sc.chi, groups=sc.groups)  # noqa: E731
    a_step, b_step = mk(fast), mk(ref)
    for step in (a_step, b_step):
        step.box = VelocityBox(sc.robot.q_min, sc.robot.q_max, v_scale * sc.robot.v_max, sc.dt)
    rng = np.random.default_rng(seed)
    lo, hi = sc.robot.q_min, sc.robot.q_max
    ticks = 0
    for _ in range(CONFIGS):
        theta = lo + (hi - lo) * rng.uniform(0.05, 0.95, lo.shape[0])
        for _ in range(STEPS):
            a, b = a_step(theta).command, b_step(theta).command
            assert a.fallback == b.fallback
            scale = max(1.0, float(np.abs(b.qdot).max()))
            # shortcut or active set on both levels, level 0 by the kernel and level 1 by the
            # solver, or both by the solver: the solver path's answer to its tolerance
            assert float(np.abs(a.qdot - b.qdot).max()) <= tol * scale
            assert a.sigma_min == pytest.approx(b.sigma_min, rel=1e-10, abs=1e-14)
            assert a.damping == pytest.approx(b.damping, rel=1e-8, abs=1e-14)
            theta = np.clip(theta + 1e-3 * rng.standard_normal(theta.shape[0]), lo, hi)
            ticks += 1
    return ticks, fast.shortcut_ticks, fast.active_set_ticks


@pytest.mark.parametrize("damping", list(QP))
def test_strict_qp_shortcut_is_the_solvers_answer(nao, panda, damping):
    total = taken = 0
    for sc, seed in ((nao, 6), (panda, 7)):
        t, k, _ = _compare_qp(sc, QP[damping], seed, tol=1e-7)
        total, taken = total + t, taken + k
    assert taken >= 5 and total - taken >= 1 or taken == total  # both branches seen (random Θ: big errors hit the box)


@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
@pytest.mark.parametrize("damping", list(QP))
def test_strict_qp_active_set_is_the_solvers_answer(nao, panda, damping, solver):
    """With a tight velocity box (a fifth of the limits) most ticks have bounds active at one level
    or both: the compiled active set (cdtsqp/control/active_set.py) gives the active-set solvers'
    answer, and does answer (it is not the solver path in disguise)."""
    for sc, seed in ((nao, 9), (panda, 10)):
        ticks, shortcut, active = _compare_qp(sc, {**QP[damping], "solver": solver}, seed, tol=1e-7, v_scale=0.2)
        assert active >= ticks // 3, (sc.spec.name if hasattr(sc, "spec") else sc, ticks, shortcut, active)


def test_iterative_solver_keeps_its_levels(panda):
    """A user who picked an iterative solver gets it: the compiled active set stands aside."""
    _, _, active = _compare_qp(panda, {**QP["sri"], "solver": "proxqp"}, seed=11, tol=1e-6, v_scale=0.2)
    assert active == 0


# ------------------------------------------------------------------ grouping and χ, compiled
def test_compiled_grouping_is_terms_stack(nao):
    """The orientation group merged by the level kernel (tasks/grouping.py Grouping) is bit for bit
    ``ControlStep._grouped`` of the split tasks (terms.stack, weighted)."""
    step = nao.control_step("cf-sri")
    rng = np.random.default_rng(8)
    lo, hi = nao.robot.q_min, nao.robot.q_max
    for _ in range(20):
        theta = lo + (hi - lo) * rng.uniform(0.05, 0.95, lo.shape[0])
        c = step.tracker.track(step.robot, theta)
        kern = step._level_kernels(step.tasks)[1]
        out = kern(c.tick, theta, 0.0)
        got, want = step._group(1, kern, out), step._grouped(kern.split(out))
        assert [t.name for t in got] == [t.name for t in want] == ["joint_limits", "orientation"]
        for a, b in zip(got, want):
            assert np.array_equal(a.e, b.e) and np.array_equal(a.N, b.N)
            assert (a.gain, a.weight, a.dof) == (b.gain, b.weight, b.dof)


def test_proximity_chi_is_the_smoothstep(nao):
    rng = np.random.default_rng(9)
    r, c = nao.robot, nao.spec.chi
    for _ in range(200):
        theta = r.q_min + (r.q_max - r.q_min) * rng.uniform(-0.05, 1.05, r.n)
        frac = np.minimum(theta - r.q_min, r.q_max - theta) / (r.q_max - r.q_min)
        u = np.clip((c.far - frac.min()) / (c.far - c.near), 0.0, 1.0)
        assert nao.chi(theta) == pytest.approx(u * u * (3 - 2 * u), abs=1e-15)
    assert np.isnan(nao.chi(np.full(r.n, np.nan)))
