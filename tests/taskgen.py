"""Random control problems shaped like the robot's, for the controller tests.

The tray task of the NAO pair (n = 10): 13 rows of rank 10 = a 4-row orientation block with a
structural zero (rows orthogonal to a unit 4-vector, like N = H⁻(h_des) C J of a unit
quaternion), a second such block, a 4-row translation block (a pure quaternion: first row
identically zero) and a 1-row distance block; dof 3 + 3 + 3 + 1. With n = 14 the same level
leaves a 4-dimensional null space for secondary tasks.

``make_problem(rng, ...)`` is the one entry point; a robot-configuration-based generator can
return the same ``ControlProblem`` (levels of TaskTerms, lb, ub, chi) and reuse every test.
"""

from __future__ import annotations

import numpy as np

from cdtsqp.control.base import ControlProblem
from cdtsqp.tasks.terms import TaskTerms


def _unit(rng, k: int) -> np.ndarray:
    v = rng.standard_normal(k)
    return v / np.linalg.norm(v)


def orientation_block(rng, n: int) -> np.ndarray:
    """4×n, rows orthogonal to a unit 4-vector u (uᵀN = 0): rank 3."""
    u = _unit(rng, 4)
    return (np.eye(4) - np.outer(u, u)) @ rng.standard_normal((4, n))


def translation_block(rng, n: int) -> np.ndarray:
    """4×n Jacobian of a pure quaternion: first row zero, rank 3."""
    N = rng.standard_normal((4, n))
    N[0] = 0.0
    return N


def tray_matrix(rng, n: int = 10, sigma_min: float | None = None) -> np.ndarray:
    """The 13×n tray level with its 10 intrinsic singular values redrawn log-uniformly in
    [1e-1, 1] (the smallest one set to ``sigma_min`` if given). Redrawing σ keeps the range, so
    the structural zeros stay exact."""
    N = np.vstack([orientation_block(rng, n), orientation_block(rng, n), translation_block(rng, n),
                   rng.standard_normal((1, n))])
    U, s, Vt = np.linalg.svd(N, full_matrices=False)
    r = 10
    sig = np.sort(10 ** rng.uniform(-1, 0, r))[::-1]
    if sigma_min is not None:
        sig[-1] = sigma_min
        sig = np.sort(sig)[::-1]
    Nr = (U[:, :r] * sig) @ Vt[:r]
    # re-impose exact structure (the SVD round trip leaves 1e-16 residues)
    for u_row in (0, 4):
        blk = Nr[u_row:u_row + 4]
        w = np.linalg.svd(blk)[0][:, -1]  # the block's left null vector
        Nr[u_row:u_row + 4] = blk - np.outer(w, w @ blk)
    Nr[8] = 0.0
    return Nr


TRAY_BLOCKS = (("rel_orientation", 0, 4, 3), ("abs_orientation", 4, 8, 3), ("abs_translation", 8, 12, 3),
               ("rel_distance", 12, 13, 1))


def tray_level(rng, n: int = 10, sigma_min: float | None = None, weights: bool = False) -> list[TaskTerms]:
    """The tray task as 4 TaskTerms (gains in [0.5, 2] 1/s, errors ~ N(0, 0.1))."""
    N = tray_matrix(rng, n, sigma_min)
    out = []
    for name, a, b, dof in TRAY_BLOCKS:
        e = 0.1 * rng.standard_normal(b - a)
        w = float(rng.uniform(0.5, 2.0)) if weights else 1.0
        out.append(TaskTerms(name, e, N[a:b].copy(), float(rng.uniform(0.5, 2.0)), w, dof))
    return out


def secondary_task(rng, n: int, rows: int = 1, name: str = "secondary") -> TaskTerms:
    """A secondary task: a 1-row gradient (joint-limit centring, manipulability) or a small block."""
    N = rng.standard_normal((rows, n))
    return TaskTerms(name, 0.1 * rng.standard_normal(rows), N, float(rng.uniform(0.2, 1.0)), 1.0, rows)


def wide_box(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds that no solution of these problems reaches  [rad/s]."""
    return -1e3 * np.ones(n), 1e3 * np.ones(n)


def make_problem(
    rng,
    n: int = 10,
    n_secondary: int = 0,
    secondary_rows: int = 1,
    sigma_min: float | None = None,
    box: tuple[np.ndarray, np.ndarray] | None = None,
    chi: float | None = None,
    weights: bool = False,
) -> ControlProblem:
    """A tray-like main level plus ``n_secondary`` secondary tasks, wide bounds by default."""
    levels = [tray_level(rng, n, sigma_min, weights)]
    if n_secondary:
        levels.append([secondary_task(rng, n, secondary_rows, f"secondary{i}") for i in range(n_secondary)])
    lb, ub = box if box is not None else wide_box(n)
    return ControlProblem(levels, lb, ub, float(rng.uniform()) if chi is None else chi)


def tight_box(rng, qdot_free: np.ndarray, share: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A box that cuts the unconstrained solution ``qdot_free`` on about half of the joints."""
    n = qdot_free.shape[0]
    m = np.abs(qdot_free)
    cut = rng.uniform(size=n) < share
    half = np.where(cut, rng.uniform(0.2, 0.8, n) * m, 2.0 * m + 0.1)
    off = rng.uniform(-0.1, 0.1, n) * half
    return off - half, off + half
