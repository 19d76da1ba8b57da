"""Level 1's SVD seeded by the directions carried from the last tick (cdtsqp/control/carried.py).

- the seed re-expresses the carried joint-space directions in a new basis of (almost) the same
  span, whatever the order and signs of its columns, and is orthonormal to round-off; a changed
  k or a span that moved away gives the cold start V = I;
- the strict shortcut seeded so gives the cold start's commands (to round-off) on closed-loop
  stretches of the NAO tray's priority scenario, and does use the seed; ``reset`` forgets it.
"""

from pathlib import Path

import numpy as np
import pytest

from cdtsqp.control.carried import carried_seed, carried_state, carry
from cdtsqp.scenario.scenario import load_scenario

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def orthonormal_rows(rng, k, n):
    q, _ = np.linalg.qr(rng.standard_normal((n, k)))
    return np.ascontiguousarray(q.T)


def test_seed_carries_the_directions_into_a_reordered_basis():
    rng = np.random.default_rng(1)
    for _ in range(50):
        n = int(rng.integers(3, 12))
        k = int(rng.integers(1, n + 1))
        Zt = orthonormal_rows(rng, k, n)
        V1 = orthonormal_rows(rng, k, k)
        W, count = carried_state(n)
        carry(W, count, V1, Zt)
        assert count[0] == k and np.allclose(W[:k], V1 @ Zt, atol=1e-15)
        # next tick: the span turned a little, its basis permuted with signs flipped
        G = 1e-3 * rng.standard_normal((n, n))
        R = np.linalg.solve(np.eye(n) - (G - G.T), np.eye(n) + (G - G.T))  # (Cayley: a rotation near I)
        new = (Zt @ R)[rng.permutation(k)] * rng.choice([-1.0, 1.0], k)[:, None]
        new = orthonormal_rows(rng, k, n) if k == n else np.ascontiguousarray(new)
        S = carried_seed(W, count, new)
        assert np.abs(S @ S.T - np.eye(k)).max() < 1e-14  # orthonormal rows, as the sweeps need
        if k < n:  # the same joint-space directions, to the span's turn
            assert np.abs(S @ new - W[:k]).max() < 1e-2
        else:  # k = n: any basis spans everything, the directions are carried exactly
            assert np.abs(S @ new - W[:k]).max() < 1e-13


def test_seed_is_cold_when_k_changes_or_the_span_moved():
    rng = np.random.default_rng(2)
    n, k = 10, 6
    Zt = orthonormal_rows(rng, k, n)
    W, count = carried_state(n)
    assert np.array_equal(carried_seed(W, count, Zt), np.eye(k))  # nothing carried yet
    carry(W, count, orthonormal_rows(rng, k, k), Zt)
    assert np.array_equal(carried_seed(W, count, Zt[:5]), np.eye(5))  # another k
    away = np.linalg.qr(np.hstack([Zt.T, rng.standard_normal((n, 4))]))[0][:, k:].T  # ⟂ the old span (4 rows)
    far = np.ascontiguousarray(np.vstack([away, Zt[:2]]))  # a k-row basis that lost most of the old span
    assert np.array_equal(carried_seed(W, count, far), np.eye(k))
    W[0, 0] = np.nan
    assert np.array_equal(carried_seed(W, count, Zt), np.eye(k))


@pytest.mark.parametrize("controller", ["qp-sri", "qp-dls"])
def test_seeded_level_1_is_the_cold_start(controller):
    sc = load_scenario(TASKS / "nao_tray_priority.yaml")
    seeded, cold = sc.control_step(controller), sc.control_step(controller)
    rng = np.random.default_rng(3)
    lo, hi = sc.robot.q_min, sc.robot.q_max
    used = 0
    for _ in range(6):
        theta = lo + (hi - lo) * rng.uniform(0.05, 0.95, lo.shape[0])
        for _ in range(25):
            a = seeded(theta).command
            state = getattr(cold.controller, "_strict_state", None)
            if state is not None:
                state.n1[0] = 0  # forget the carried directions: level 1 from V = I
            b = cold(theta).command
            used += int(seeded.controller._strict_state.n1[0] > 0)
            assert (a.sigma_min, a.damping, a.fallback, a.status) == (b.sigma_min, b.damping, b.fallback, b.status)
            assert np.abs(a.qdot - b.qdot).max() <= 1e-12 * max(1.0, np.abs(b.qdot).max())
            theta = np.clip(theta + 1e-3 * rng.standard_normal(theta.shape[0]), lo, hi)
    assert used >= 140  # the seed is carried (not the cold start in disguise)
    assert seeded.controller.shortcut_ticks + seeded.controller.active_set_ticks == 150
    from cdtsqp.control.strict_qp import _state

    ctrl = seeded.controller
    assert _state(ctrl, sc.robot.n).n1[0] > 0
    seeded.reset()  # a new run starts cold, as level 0's warm SVD does
    assert _state(ctrl, sc.robot.n).n1[0] == 0
