"""The strict tick's glue folded into compiled calls is the same computation, bit for bit.

- ``LevelStack.fill`` of a level kernel's :class:`~cdtsqp.tasks.terms.StackedTerms` (one compiled
  pass, docs/design.md §5.3 "Assembly") ≡ the task-by-task fill of the same TaskTerms, for the
  χ weights of eq. (9), zero and NaN weights, weighted or not, on one LevelStack used both ways;
- a StackedTerms whose items were replaced is stacked task by task;
- the strict kernel's own scaling of level 1 (``strict_qp_stacked``) ≡ LevelStack's, and a
  non-finite level 1 found there is reported as the reference path reports it;
- a level kernel's merged level 0 (MergedTerms) is stacked as it is.
"""

import math

import numpy as np
import pytest

from cdtsqp.control.assembly import LevelStack
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.tasks.terms import StackedTerms, TaskTerms

TASKS = __import__("pathlib").Path(__file__).resolve().parents[1] / "tasks"


@pytest.fixture(scope="module")
def nao():
    return load_scenario(TASKS / "nao_tray_priority.yaml")


def level_terms(step, theta):
    """Level 1 of the step at Θ from its kernel: grouped (StackedTerms) and split (StackedTerms)."""
    c = step.tracker.track(step.robot, theta)
    kern = step._level_kernels(step.tasks)[1]
    out = kern(c.tick, theta, 0.0)
    return step._group(1, kern, out), kern.split(out)


def same(a, b):
    assert a.N.shape == b.N.shape and a.Ke.shape == b.Ke.shape
    assert np.array_equal(a.N, b.N, equal_nan=True) and np.array_equal(a.Ke, b.Ke, equal_nan=True)
    assert a.dof == b.dof


def test_stacked_fill_is_the_task_by_task_fill(nao):
    step = nao.control_step("qp-sri")
    rng = np.random.default_rng(17)
    lo, hi = nao.robot.q_min, nao.robot.q_max
    reused = LevelStack()  # one stack alternating between both paths keeps them consistent
    for i in range(60):
        theta = lo + (hi - lo) * rng.uniform(0.05, 0.95, lo.shape[0])
        for terms in level_terms(step, theta):
            assert type(terms) is StackedTerms and terms.intact()
            chi = (0.0, 1.0, float(rng.uniform()))[i % 3]
            scale = [chi, 1.0 - chi] + [1.0] * (len(terms) - 2)
            for weighted in (True, False):
                fast, slow = LevelStack(), LevelStack()
                a = fast.fill(terms, weighted=weighted, scale=scale)
                b = slow.fill(list(terms), weighted=weighted, scale=scale)
                same(a, b)
                assert fast.raw_dof == slow.raw_dof
                assert fast.finite() and slow.finite()
                same(reused.fill(terms, weighted, scale), b)
                same(reused.fill(list(terms), weighted, scale), b)
                assert reused.raw_dof == slow.raw_dof


def test_stacked_fill_reports_non_finite_and_edited_lists(nao):
    step = nao.control_step("qp-sri")
    grouped, _ = level_terms(step, nao.theta0)
    bad = grouped.N.copy()
    bad[-1, 3] = np.nan
    nan = StackedTerms([TaskTerms(t.name, t.e, bad[a:b], t.gain, t.weight, t.dof)
                        for t, a, b in zip(grouped, grouped.bounds[:-1], grouped.bounds[1:])],
                       grouped.e, bad, grouped.bounds)
    for terms, scale in ((nan, [0.5, 0.5]), (grouped, [math.nan, 1.0])):  # a NaN entry; a NaN weight
        fast, slow = LevelStack(), LevelStack()
        same(fast.fill(terms, True, scale), slow.fill(list(terms), True, scale))
        assert not fast.finite() and not slow.finite()
    # an edited list (a task replaced) is no longer the arrays it was built from: task by task
    edited = StackedTerms(list(grouped), grouped.e, grouped.N, grouped.bounds)
    t = edited[1]
    edited[1] = TaskTerms(t.name, 2.0 * t.e, 3.0 * t.N, t.gain, t.weight, t.dof)
    assert not edited.intact()
    same(LevelStack().fill(edited, True, [0.3, 0.7]), LevelStack().fill(list(edited), True, [0.3, 0.7]))
    assert np.array_equal(LevelStack().fill(edited, True, [0.3, 0.7]).N[grouped.bounds[1]:],
                          (3.0 * t.N) * math.sqrt(0.7))


@pytest.mark.parametrize("level", [0, 1])
def test_non_finite_level_reported_as_by_the_reference(nao, level):
    """The strict shortcut leaves a NaN in level 0 to its kernel (which declines it) and checks
    level 1 while stacking it: the command and status are the reference path's."""
    fast, ref = nao.control_step("qp-sri"), nao.control_step("qp-sri")
    ref.controller.reference = True
    theta = nao.theta0
    prob, _ = fast.problem(fast.tracker.track(fast.robot, theta), theta)
    t = prob.levels[level][-1]
    bad = t._replace(N=np.where(np.arange(t.N.size).reshape(t.N.shape) == 7, np.nan, t.N))
    levels = [list(lv) for lv in prob.levels]
    levels[level][-1] = bad
    broken = prob._replace(levels=levels)
    a, b = fast.controller.compute(broken), ref.controller.compute(broken)
    assert a.fallback and b.fallback and a.status == b.status and f"level {level}" in a.status
    assert np.array_equal(a.qdot, b.qdot)


def test_step_chi_is_the_scenario_chi(nao):
    step = nao.control_step("qp-sri")
    rng = np.random.default_rng(18)
    r = nao.robot
    for _ in range(50):
        theta = r.q_min + (r.q_max - r.q_min) * rng.uniform(-0.05, 1.05, r.n)
        assert step._chi_of(theta) == nao.chi(theta)
    assert np.isnan(step._chi_of(np.full(r.n, np.nan)))


@pytest.mark.parametrize("controller", ["qp-sri", "cf-sri"])
def test_two_levels_in_one_call_are_the_two_calls(nao, controller):
    """LevelKernel.pair (a two-level step's kernels in one compiled call) gives each level's own
    call's outputs bit for bit, the per-task norms too, and None for a non-finite level alone."""
    step = nao.control_step(controller)
    k0, k1 = step._level_kernels(step.tasks)
    rng = np.random.default_rng(21)
    r = nao.robot
    for i in range(40):
        theta = r.q_min + (r.q_max - r.q_min) * rng.uniform(0.02, 0.98, r.n)
        tick = step.tracker.track(step.robot, theta).tick
        seen = theta.copy()
        if i % 10 == 9:
            seen[3] = np.nan  # level 1's joint-limit task reads Θ: that level alone is not finite
        n_pair, n_own = np.full(5, -1.0), np.full(5, -1.0)
        got = k0.pair(k1, tick, seen, 0.0, n_pair, step._offsets)
        want = [k0(tick, seen, 0.0, True, n_own, step._offsets[0]), k1(tick, seen, 0.0, False, n_own, step._offsets[1])]
        assert np.array_equal(n_pair, n_own, equal_nan=True)
        assert (got[1] is None) == (want[1] is None) == (i % 10 == 9) and got[0] is not None
        for a, b in zip(got, want):
            if b is None:
                continue
            assert np.array_equal(a.buf, b.buf) and np.array_equal(a.err, b.err) and np.array_equal(a.grouped, b.grouped)
            if b.merged is not None:
                assert np.array_equal(a.merged.e, b.merged.e) and np.array_equal(a.merged.N, b.merged.N)
                assert (a.merged.name, a.merged.dof, type(a.merged)) == (b.merged.name, b.merged.dof, type(b.merged))
        assert got[1] is None or [t.name for t in step._group(1, k1, got[1])] == ["joint_limits", "orientation"]
        assert np.array_equal(k0.pair(k1, tick, seen, 0.0, None, step._offsets)[0].merged.e, want[0].merged.e)


def test_box_and_chi_in_one_call_are_the_two_calls(nao):
    """VelocityBox.with_chi (the box and the proximity χ in one compiled call, as a QP step asks for
    both) gives the box's and χ's own values bit for bit, and the box's errors."""
    from cdtsqp.errors import InputError

    step = nao.control_step("qp-sri")
    assert step._box_chi is step._chi_of
    rng = np.random.default_rng(20)
    r = nao.robot
    for _ in range(200):
        theta = r.q_min + (r.q_max - r.q_min) * rng.uniform(-0.05, 1.05, r.n)
        lb, ub, chi = step.box.with_chi(theta, step._box_chi)
        lb2, ub2 = step.box(theta)
        assert np.array_equal(lb, lb2) and np.array_equal(ub, ub2) and chi == nao.chi(theta)
        prob, _ = step.problem(step.tracker.track(step.robot, theta), theta)
        assert prob.chi == chi and np.array_equal(prob.lb, lb) and np.array_equal(prob.ub, ub)
    for bad in (np.full(r.n, np.nan), np.zeros(r.n + 1), np.zeros((2, r.n))):
        with pytest.raises(InputError, match="joint positions"):
            step.box.with_chi(bad, step._box_chi)


@pytest.mark.parametrize("bad", ["crossed", "nan"])
def test_invalid_box_reported_as_by_the_reference(nao, bad):
    """A crossed or NaN box is refused by QpController.compute before the strict shortcut, with
    the reference path's fallback and status (q̇ the same)."""
    fast, ref = nao.control_step("qp-sri"), nao.control_step("qp-sri")
    ref.controller.reference = True
    theta = nao.theta0
    prob, _ = fast.problem(fast.tracker.track(fast.robot, theta), theta)
    lb, ub = prob.lb.copy(), prob.ub.copy()
    lb[4] = ub[4] + 0.1 if bad == "crossed" else np.nan
    broken = prob._replace(lb=lb, ub=ub)
    a, b = fast.controller.compute(broken), ref.controller.compute(broken)
    assert a.fallback and b.fallback and a.status == b.status and "invalid velocity box" in a.status
    assert np.array_equal(a.qdot, b.qdot)
    assert np.array_equal(fast.controller.compute(prob).qdot, ref.controller.compute(prob).qdot) or \
        np.allclose(fast.controller.compute(prob).qdot, ref.controller.compute(prob).qdot, atol=1e-9)


def test_strict_kernel_scales_level_1_as_the_stack_does(nao):
    """Level 1 as StackedTerms, scaled inside the strict kernel, gives the command (bit for bit) and
    counters of the same level stacked by LevelStack first (a plain list takes that path), over
    random Θ and χ of eq. (9) including 0 and 1."""
    fast, slow = nao.control_step("qp-sri"), nao.control_step("qp-sri")
    rng = np.random.default_rng(19)
    r = nao.robot
    for i in range(60):
        theta = r.q_min + (r.q_max - r.q_min) * rng.uniform(0.02, 0.98, r.n)
        prob, _ = fast.problem(fast.tracker.track(fast.robot, theta), theta)
        assert type(prob.levels[1]) is StackedTerms and prob.levels[1].intact()
        prob = prob._replace(chi=(0.0, 1.0, float(rng.uniform()))[i % 3])
        listed = prob._replace(levels=[prob.levels[0], list(prob.levels[1])])
        a, b = fast.controller.compute(prob), slow.controller.compute(listed)
        assert np.array_equal(a.qdot, b.qdot) and a.status == b.status
        assert (a.sigma_min, a.damping, a.iterations, a.fallback) == (b.sigma_min, b.damping, b.iterations, b.fallback)
    for name in ("shortcut_ticks", "active_set_ticks"):
        assert getattr(fast.controller, name) == getattr(slow.controller, name)
    assert fast.controller._svd.calls == slow.controller._svd.calls


@pytest.mark.parametrize("where", ["entry", "weight"])
def test_strict_kernel_non_finite_level_1_reported_as_by_the_reference(nao, where):
    """A NaN in level 1's StackedTerms (an entry, or a negative weight: √w NaN) found by the strict kernel while it
    scales the level: nothing solved there, the solver path reports it as the reference path does."""
    fast, ref = nao.control_step("qp-sri"), nao.control_step("qp-sri")
    ref.controller.reference = True
    theta = nao.theta0
    prob, _ = fast.problem(fast.tracker.track(fast.robot, theta), theta)
    g = prob.levels[1]
    bad = g.N.copy()
    if where == "entry":
        bad[-1, 3] = np.nan
    w = [-1.0 if where == "weight" and k == 0 else t.weight for k, t in enumerate(g)]  # (√w is NaN)
    lv1 = StackedTerms([TaskTerms(t.name, t.e, bad[a:b], t.gain, wk, t.dof)
                        for t, wk, a, b in zip(g, w, g.bounds[:-1], g.bounds[1:])], g.e, bad, g.bounds)
    broken = prob._replace(levels=[prob.levels[0], lv1], chi=0.5)
    from cdtsqp.control.strict_kernel import NONFINITE1
    from cdtsqp.control.strict_qp import _solve

    A0, b0, dof0 = LevelStack().fill(prob.levels[0], weighted=True)
    assert _solve(fast.controller, A0, b0, dof0, None, None, 0, prob.lb, prob.ub, True, (lv1, [0.5, 0.5]))[0] == NONFINITE1
    listed = nao.control_step("qp-sri")  # the same level as a plain list: stacked and checked before the kernel
    a, b = fast.controller.compute(broken), ref.controller.compute(broken)
    c = listed.controller.compute(broken._replace(levels=[broken.levels[0], list(broken.levels[1])]))
    assert a.fallback and b.fallback and a.status == b.status == c.status and "level 1" in a.status
    assert np.array_equal(a.qdot, b.qdot) and np.array_equal(a.qdot, c.qdot)
    assert fast.controller._svd.calls == listed.controller._svd.calls


def test_merged_level_is_taken_as_it_is(nao):
    """A level kernel's merged level 0 (MergedTerms) is stacked without copies or checks; a copy
    with a changed field is a plain TaskTerms again, stacked (and scaled) as any task."""
    from cdtsqp.tasks.terms import MergedTerms

    step = nao.control_step("qp-sri")
    prob, _ = step.problem(step.tracker.track(step.robot, nao.theta0), nao.theta0)
    t = prob.levels[0][0]
    assert type(t) is MergedTerms and t.gain == 1.0 and t.weight == 1.0
    v = LevelStack().fill([t], weighted=True)
    assert v.N is t.N and v.Ke is t.e and v.dof == min(t.dof, t.N.shape[1])
    t2 = t._replace(gain=2.0)
    assert type(t2) is TaskTerms
    assert np.array_equal(LevelStack().fill([t2], weighted=True).Ke, 2.0 * t.e)
