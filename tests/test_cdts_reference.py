"""The plain-numpy CDTS (cdtsqp/cdts/reference.py) against the compiled tick and against central differences.

- the compiled tick ≡ the reference, every slot of its arrays ``(v, Js)`` and every Cdts view, to
  1e-12, through both ``CdtsTracker.track`` (fused kinematics, branch tracked across ticks) and
  ``cdts(arm_poses(...))``, on random configurations of every shipped robot;
- the reference's Jacobians ≡ central differences of its own values over Θ of the full chain
  (``J1, J2`` from the kinematics), where the paper's eq. (6) J_a is off (docs/design.md §3);
- the layout table ``TICK`` tiles ``v`` and ``Js`` without overlap.
"""

import subprocess
import sys

import numpy as np
import pytest

from cdtsqp import dq
from cdtsqp.cdts.kernel import JS_SLOTS, TICK, TICK_LAYOUT, V_SIZE
from cdtsqp.cdts.reference import cdts_reference, paper_absolute_jacobian
from cdtsqp.cdts.space import CdtsTracker, cdts
from cdtsqp.robot.kinematics import ArmPoses, arm_poses
from cdtsqp.robot.model import load_robot

CONFIGS = 200
TOL = 1e-12  # reference ≡ kernel (relative to max(1, |value|))
H = 1e-6  # central-difference step [rad]
FD_TOL = 1e-6
# the Jacobian of each quantity of the tick, by the reference's name
JACOBIAN = {"x1": "J1", "x2": "J2", "x_r": "J_r", "s": "J_s", "p_r": "J_pr", "x_r_half": "J_r_half",
            "x_a": "J_a", "p_a": "J_pa"}
# Cdts attribute -> the reference's name
VIEWS = {"x1": "x1", "x2": "x2", "J1": "J1", "J2": "J2", "x_r": "x_r", "J_r": "J_r", "x_r_half": "x_r_half",
         "J_r_half": "J_r_half", "x_a": "x_a", "J_a": "J_a", "relative_translation": "p_r",
         "relative_translation_jacobian": "J_pr", "absolute_translation": "p_a",
         "absolute_translation_jacobian": "J_pa"}


@pytest.fixture(scope="module", params=["nao_h25", "panda_dual"])
def robot(request):
    return load_robot(request.param)


def random_configs(robot, k, seed):
    return np.random.default_rng(seed).uniform(robot.q_min, robot.q_max, size=(k, robot.n))


def worst(got, want) -> float:
    """``max |got − want|`` relative to ``max(1, max |want|)``."""
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape
    return float(np.abs(got - want).max(initial=0.0) / max(1.0, np.abs(want).max(initial=0.0)))


def tick_arrays(ref: dict, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The reference laid out as the compiled tick's ``(v, Js)`` by the layout table."""
    v, Js = np.zeros(V_SIZE), np.zeros((JS_SLOTS, 8, n))
    for name, slot in TICK.items():
        if name == "one":
            v[slot.values] = 1.0
        elif name == "m":  # the upper triangle of (I − v vᵀ)/s₀ = 2 K[1:, 1:]
            v[slot.values] = 2.0 * ref["K"][1:, 1:][np.triu_indices(3)]
        elif name in ref:
            v[slot.values] = ref[name]
        if slot.js is not None and JACOBIAN[name] in ref:
            Js[slot.js, slot.rows] = ref[JACOBIAN[name]]
    return v, Js


def test_reference_is_the_compiled_tick(robot):
    """Every slot of (v, Js) and every Cdts view, through track (tracked branch) and cdts(arm_poses)."""
    tracker = CdtsTracker()
    err, paper = {}, 0.0
    for theta in random_configs(robot, CONFIGS, seed=21):
        prev = tracker._prev  # the branch the tracker holds (the previous, unrelated, configuration)
        arms = arm_poses(robot, theta)
        for path, c, ref in (("track", tracker.track(robot, theta), cdts_reference(*arms, prev)),
                             ("cdts", cdts(arms), cdts_reference(*arms))):
            v, Js = tick_arrays(ref, robot.n)
            err[path, "v"] = max(err.get((path, "v"), 0.0), worst(c.tick[0], v))
            err[path, "Js"] = max(err.get((path, "Js"), 0.0), worst(c.tick[1], Js))
            for attr, name in VIEWS.items():
                err[path, attr] = max(err.get((path, attr), 0.0), worst(getattr(c, attr), ref[name]))
            paper = max(paper, worst(paper_absolute_jacobian(ref), c.J_a))
    bad = {k: e for k, e in err.items() if e > TOL}
    assert not bad, f"compiled tick off the numpy reference: {bad}"
    assert paper > 1e3 * TOL  # the comparison tells the exact J_a from eq. (6)'s


def test_reference_and_tick_agree_on_a_half_turn(robot):
    """P(x_r) = −1: x_r/2 is not unique; both give x_r and J_r only."""
    arms = arm_poses(robot, robot.q_home)
    same = ArmPoses(arms.x1, arms.x1, arms.J1, arms.J2)  # x2* x1 = 1, taken on the branch −1
    ref = cdts_reference(*same, -np.eye(8)[0])
    tracker = CdtsTracker()
    tracker.reset(-np.eye(8)[0])
    c = tracker.update(same)
    assert c.tick is None and "x_a" not in ref and "s" not in ref
    assert worst(c.x_r, ref["x_r"]) <= TOL and worst(c.J_r, ref["J_r"]) <= TOL
    assert ref["x_r"][0] == pytest.approx(-1.0)


def central_difference(f, theta):
    cols = []
    for j in range(theta.size):
        tp, tm = theta.copy(), theta.copy()
        tp[j] += H
        tm[j] -= H
        cols.append((f(tp) - f(tm)) / (2 * H))
    return np.array(cols).T


def test_reference_jacobians_are_central_differences(robot):
    """J_r (eq. 5), the exact J_a and the rest against differences of the reference's own values."""
    err, paper = {}, []
    for theta in random_configs(robot, CONFIGS, seed=22):
        ref = cdts_reference(*arm_poses(robot, theta))
        x_r = ref["x_r"]  # differences on the branch of the centre

        def values(t):
            q = cdts_reference(*arm_poses(robot, t), x_r)
            return np.concatenate([q[name] for name in JACOBIAN])

        fd = central_difference(values, theta)
        row = 0
        for name, jac in JACOBIAN.items():
            size = ref[name].size
            err[jac] = max(err.get(jac, 0.0), float(np.abs(ref[jac] - fd[row:row + size]).max()))
            if name == "x_a":
                paper.append(float(np.abs(paper_absolute_jacobian(ref) - fd[row:row + size]).max()))
            row += size
    bad = {k: e for k, e in err.items() if e > FD_TOL}
    assert not bad, f"reference Jacobians off central differences (max abs error): {bad}"
    assert max(paper) > 1e3 * FD_TOL  # the test can fail: eq. (6) as printed does
    assert np.median(paper) > FD_TOL


def test_reference_x_a_is_at_the_midpoint_of_the_hands(robot):
    """Eq. (3) with the decoupled x_r/2: p_a is the midpoint of the hands, x_r/2 squares to P(x_r)."""
    for theta in random_configs(robot, 20, seed=23):
        ref = cdts_reference(*arm_poses(robot, theta))
        mid = 0.5 * (dq.translation_quat(ref["x1"]) + dq.translation_quat(ref["x2"]))
        np.testing.assert_allclose(ref["p_a"], mid, rtol=0, atol=TOL)
        np.testing.assert_allclose(dq.qmul(ref["s"], ref["s"]), ref["x_r"][:4], rtol=0, atol=TOL)


def test_layout_table_tiles_the_tick_arrays():
    """TICK places every quantity once: the values tile v, the Jacobians never share rows."""
    covered = np.zeros(V_SIZE, dtype=int)
    rows = np.zeros((JS_SLOTS, 8), dtype=int)
    for name, slot in TICK.items():
        covered[slot.values] += 1
        if slot.js is not None:
            assert slot.row + slot.size <= 8, name
            rows[slot.js, slot.rows] += 1
    assert (covered == 1).all()
    assert rows.max() == 1
    assert TICK_LAYOUT == {k: (TICK[k].at, TICK[k].js, TICK[k].row) for k in TICK_LAYOUT}


def test_reference_imports_neither_the_kernel_nor_numba():
    code = ("import sys, cdtsqp.cdts.reference; "
            "bad = [m for m in sys.modules if m == 'numba' or m.startswith('cdtsqp.cdts.kernel')]; "
            "sys.exit(str(bad) if bad else 0)")
    subprocess.run([sys.executable, "-c", code], check=True)
