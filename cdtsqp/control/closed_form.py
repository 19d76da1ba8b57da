"""The paper's closed-form laws (§III-B/C): (7) main task, (8) one secondary task, (9–10) two.

    (7)    q̇ = N⁺ K e
    (8)    q̇ = N⁺ K e + P z,           z = (N_s P)⁺ (K_s e_s − N_s N⁺ K e)
    (9)    q̇ = N⁺ K e + P (χ z₁ + (1 − χ) z₂),   z_i as in (8) for secondary task i   (10)

``N⁺`` is pinv / tsvd / DLS / SRI (cdtsqp/control/inversions.py); a secondary task's ``K_s e_s`` plays the
part of the paper's ``ṡ_null`` and its ``N_s`` of ``J_null``. The paper's (10) prints
``ṡ_null − N⁺ K e``: a typo (a task-space vector minus a joint-space one); the least-squares
derivation just above it gives ``ṡ_null − J_null N⁺ K e``, which is what is computed here.

Choices (documented because the paper leaves them open):
- ``P`` is the orthogonal projector ``V_null V_nullᵀ`` on the null space of the main task's
  intrinsic part (``I − N⁺N`` of the undamped inverse; of the truncated one for tsvd). With the
  damped ``I − N⁺N`` (not a projector), ``(N_s P)⁺`` amplifies its λ²/σ² leak back to O(1):
  on the 10-joint tray task the secondary task is then met exactly and the main task is lost.
  With the orthogonal P, ``N P z = 0``: the secondary task never disturbs the main one.
- ``(N_s P)⁺`` uses the controller's own inversion (pinv, tsvd, DLS or SRI on the intrinsic
  singular values of ``N_s P``): Chiaverini's singularity-robust task priority. With pinv it is
  the paper's law (8) exactly (the strict QP without damping reproduces it, tested). With a
  plain pinv under DLS/SRI, an algorithmic singularity (‖N_s P‖ → 0, e.g. the joint-limit
  gradient is symmetric and the tray task's free direction antisymmetric at every mirrored NAO
  configuration) makes z grow as 1/‖N_s P‖: 0.5 mrad of encoder noise then gave 300–1500 rad/s
  bursts. Damped, z stays bounded, and the strict QP with the same damping on its lower level
  (the SVD of ``A_ℓ Z``) reproduces this law too.
- ``secondary_inversion: dls`` replaces the own inversion of ``(N_s P)⁺`` by one fixed DLS
  (``secondary_lambda``) in every controller, so runs differ only by their main-task inversion;
  ``null_space: gradient`` replaces z by gradient projection ``−K_s ∇c`` (Liégeois), which needs
  no inverse of ``N_s P`` and so has no algorithmic singularity (docs/design.md §5.2).
- Laws (8)–(10) run as one compiled call per tick (cdtsqp/control/strict_kernel.py); the Python
  functions below are the reference it is tested against (``ClosedFormController(reference=True)``
  runs them) and the path taken whenever the kernel declines (a sweep that does not converge, a
  non-finite value).
- The closed form ignores the velocity box and the general rows of ``ControlProblem.constraints``
  (it is the paper's law; an explicit law cannot enforce inequalities): use the QP for those. The
  run loop reports box violations.
"""

from __future__ import annotations

import numpy as np

from cdtsqp.control.assembly import LevelStack, all_finite
from cdtsqp.control.base import Command, ControlProblem, check_levels, zero_command
from cdtsqp.control.config import ClosedFormConfig
from cdtsqp.control.inversions import (
    Inversion,
    Method,
    Pinv,
    Svd,
    apply_inverse,
    invert,
    method_code,
    svd,
)
from cdtsqp.control.jacobi import WarmSvd
from cdtsqp.control.strict_kernel import SECONDARY_RCOND, strict_law

_ONE = np.ones((1, 1))  # U of a 1-row matrix's SVD


def main_law(inv: Inversion, Ke: np.ndarray) -> np.ndarray:
    """Law (7), ``q̇ = N⁺ K e``  [rad/s], for an inversion already built (laws 8–10 need its P).

    The same product as :func:`cdtsqp.control.inversions.law7` (``filtered_product`` with the
    inversion's filter factors); without secondary tasks the controller calls ``law7`` itself,
    fused with the warm SVD (``WarmSvd.apply``).
    """
    return inv.apply(Ke)


def null_space_step(V_null: np.ndarray, N_s: np.ndarray, r_s: np.ndarray, dof: int, method: Method) -> np.ndarray:
    """``P z`` with ``z = (N_s P)⁺ r_s``, ``P = V_null V_nullᵀ``, ``⁺`` by ``method``.

    Because P is an orthogonal projector, ``(N_s P)⁺ = V_null (N_s V_null)⁺`` and
    ``P z = V_null (N_s V_null)⁺ r_s``: a k-column problem instead of an n-column one.
    ``dof`` is the secondary task's intrinsic rank (capped by k).
    """
    n, k = V_null.shape
    if k == 0:
        return np.zeros(n)
    B = N_s @ V_null  # (m_s, k)
    if float(np.abs(B).max()) <= SECONDARY_RCOND * float(np.abs(N_s).max()):
        return np.zeros(n)  # the secondary task has no component in the free directions
    factors = None
    if B.shape[0] == 1:  # 1-row secondary task: its SVD is σ = ‖b‖, u = 1, v = b/‖b‖ (no LAPACK call)
        b = B[0]
        sigma = float(np.sqrt(b @ b))
        factors = Svd(_ONE, np.array([sigma]), (b / sigma)[None, :])
    return V_null @ apply_inverse(B, dof, method, r_s, factors).x
def gradient_step(V_null: np.ndarray, N_s: np.ndarray, e_s: np.ndarray, gain: float) -> np.ndarray:
    """Gradient projection ``P z`` with ``z = −K_s ∇c`` (Liégeois; the form law (8) generalises)  [rad/s].

    ``ė_s = −N_s q̇`` gives ``∇e_s = −N_sᵀ``. A one-row task descends ``c = |e_s|``:
    ``z = K_s sign(e_s) N_sᵀ`` (joint-limit centring, ``e_s = −s``, ``N_s = ∇sᵀ``: ``z = −K_s ∇s``);
    a task of several rows descends ``c = ½‖e_s‖²``: ``z = K_s N_sᵀ e_s``.
    """
    if V_null.shape[1] == 0:
        return np.zeros(V_null.shape[0])
    r = np.sign(e_s) if N_s.shape[0] == 1 else e_s
    z = gain * (N_s.T @ r)
    return V_null @ (V_null.T @ z)


def null_space_leverage(V_null: np.ndarray, grad: np.ndarray) -> float:
    """``‖V_nullᵀ ∇s‖ / ‖∇s‖`` ∈ [0, 1]: how much of a gradient the free directions can follow  [1].

    At a mirrored configuration of a mirror-symmetric task the free direction is antisymmetric
    and the joint-limit gradient symmetric, so the leverage is 0 there (docs/design.md §5.2).
    """
    g = float(np.linalg.norm(grad))
    return float(np.linalg.norm(V_null.T @ grad)) / g if g > 0 else 0.0


def secondary_residual(N_s: np.ndarray, Ke_s: np.ndarray, qdot_main: np.ndarray) -> np.ndarray:
    """``K_s e_s − N_s N⁺ K e``: what the secondary task still asks for after the main task."""
    return Ke_s - N_s @ qdot_main


def law8(inv: Inversion, Ke: np.ndarray, N_s: np.ndarray, Ke_s: np.ndarray, dof: int = 1,
         method: Method = Pinv()) -> np.ndarray:
    """Law (8) for one secondary task of intrinsic rank ``dof``, ``(N_s P)⁺`` by ``method``  [rad/s]."""
    q1 = main_law(inv, Ke)
    return q1 + null_space_step(inv.V_null, N_s, secondary_residual(N_s, Ke_s, q1), dof, method)


def law9(
    inv: Inversion,
    Ke: np.ndarray,
    secondary: tuple[tuple[np.ndarray, np.ndarray, int], tuple[np.ndarray, np.ndarray, int]],
    chi: float,
    method: Method = Pinv(),
) -> np.ndarray:
    """Laws (9–10): two secondary tasks ``(N_i, K_i e_i, dof_i)`` blended by χ ∈ [0, 1]  [rad/s]."""
    q1 = main_law(inv, Ke)
    (N1, Ke1, d1), (N2, Ke2, d2) = secondary
    Pz1 = null_space_step(inv.V_null, N1, secondary_residual(N1, Ke1, q1), d1, method)
    Pz2 = null_space_step(inv.V_null, N2, secondary_residual(N2, Ke2, q1), d2, method)
    return q1 + chi * Pz1 + (1.0 - chi) * Pz2


class ClosedFormController:
    """Laws (7), (8) or (9–10) depending on how many secondary tasks level 1 holds (0, 1, 2).

    Ignores the velocity box and ``ControlProblem.constraints``: the laws cannot enforce
    inequalities (``uses_bounds = uses_constraints = False``); the QP path does.
    """

    uses_bounds = False  # the paper's laws ignore the velocity box (ControlProblem.lb/ub may be None)
    uses_constraints = False  # nor the general rows (ControlProblem.constraints are not read)
    weighted = False  # the laws stack tasks as they are (weights are the QP's)

    def __init__(self, name: str, config: ClosedFormConfig, reference: bool = False):
        self.name = name
        self.config = config
        self.method: Method = config.method()
        self.secondary: Method = config.secondary_method()  # (N_s P)⁺ of law (8)
        self.reference = reference  # True: laws (8)–(10) by the Python functions above, never compiled
        self.compiled_ticks = 0  # ticks laws (8)–(10) took in the compiled kernel
        self._codes = (method_code(self.method), method_code(self.secondary))
        self._main = LevelStack()
        self._svd = WarmSvd()  # the main level's SVD, seeded by the previous tick's

    def reset(self) -> None:
        self._main = LevelStack()
        self._svd.reset()

    def compute(self, problem: ControlProblem) -> Command:
        check_levels(problem)
        N, Ke, dof = self._main.fill(problem.levels[0])
        n = N.shape[1]
        if not self._main.finite():
            return zero_command(n, "non-finite task terms")
        sec = problem.levels[1] if len(problem.levels) > 1 else []
        if not sec:  # law (7): N⁺ K e straight from the SVD, no Inversion built
            qdot, sigma_min, damping = self._svd.apply(N, dof, self.method, Ke)
        else:
            fast = None if self.reference else self._compiled(N, Ke, dof, sec, problem.chi)
            if fast is not None:
                return fast
            inv = invert(N, dof, self.method, svd(N) if self.reference else self._svd(N))
            sigma_min, damping = inv.sigma_min, inv.damping
            if self.config.null_space == "gradient":
                steps = [gradient_step(inv.V_null, t.N, t.e, t.gain) for t in sec]
                qdot = main_law(inv, Ke) + (steps[0] if len(steps) == 1 else
                                            problem.chi * steps[0] + (1.0 - problem.chi) * steps[1])
            elif len(sec) == 1:
                t = sec[0]
                qdot = law8(inv, Ke, t.N, t.gain * t.e, t.dof, self.secondary)
            else:
                a, b = sec
                qdot = law9(inv, Ke, ((a.N, a.gain * a.e, a.dof), (b.N, b.gain * b.e, b.dof)), problem.chi,
                            self.secondary)
        if not all_finite(qdot):
            return zero_command(n, "non-finite command")
        return Command(qdot, sigma_min, damping, "ok", False)

    def _compiled(self, N: np.ndarray, Ke: np.ndarray, dof: int, sec: list, chi: float) -> Command | None:
        """Laws (8)–(10) in one compiled call (cdtsqp/control/strict_kernel.py); None: the kernel
        declined (or the terms are not plain float64 arrays), the Python path decides."""
        a = sec[0]
        b = sec[1] if len(sec) > 1 else a
        arrays = (a.N, a.e, b.N, b.e)
        if not all(x.dtype.type is np.float64 for x in arrays) or a.dof < 1 or b.dof < 1 or \
                a.e.ndim != 1 or b.e.ndim != 1 or a.N.ndim != 2 or b.N.ndim != 2:
            return None
        m, n = N.shape
        N, Vt = self._svd.seed(N)
        (kind, p0, p1, p2), (sk, s0, s1, s2) = self._codes
        qdot, ok, sigma_min, damping = strict_law(
            N, Ke if Ke.dtype.type is np.float64 else Ke.astype(np.float64), Vt, self._svd.reorth,
            min(int(dof), m, n), kind, p0, p1, p2,
            a.N, a.e, float(a.gain), int(a.dof), b.N, b.e, float(b.gain), int(b.dof), len(sec), float(chi),
            self.config.null_space == "gradient", sk, s0, s1, s2)
        if not ok:
            return None
        self._svd.accept(Vt)
        self.compiled_ticks += 1
        return Command(qdot, float(sigma_min), float(damping), "ok", False)
