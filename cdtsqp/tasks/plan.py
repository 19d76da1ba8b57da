"""What a task hands the compiled level kernel (cdtsqp/tasks/kernel.py): its kind and its numbers.

A task type that the kernel can evaluate returns a :class:`Plan` from ``Task.plan(n)``; the
kernel reads only plans, never task classes. Kept apart from the kernel so that building tasks
does not import numba.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# the kernel's task kinds (docs/design.md §4)
INVARIANT = 0  # pose / orientation: e = 1 − σ H⁻(h_des) C h, N = σ H⁻(h_des) C J (short way round)
DIFFERENCE = 1  # translation: e = p_des − p, N = J_p
DISTANCE = 2  # squared distance: e = d²_des − ‖p‖², N = 2 pᵀ J_p
POSTURE = 3  # e = Θ_des − Θ, N = I
CENTERING = 4  # joint-limit centring: e = −½‖Θ − Θ̄‖², N = (Θ − Θ̄)ᵀ


class Plan(NamedTuple):
    """One task as the kernel evaluates it."""

    kind: int  # one of the kinds above
    rows: int  # rows of e and N
    reads: str | None  # the CDTS quantity it reads (a key of cdtsqp.cdts.kernel.TICK_LAYOUT), or None
    target: np.ndarray  # the coefficients the kernel reads (INVARIANT: h_des, which NC encodes)
    NC: np.ndarray | None = None  # INVARIANT: H⁻(h_des) C (rows × rows), or None: the kernel builds it from h_des
