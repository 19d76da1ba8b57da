"""The null-space leverage of the joint-limit gradient along a run: |∇s·n| / ‖∇s‖ (docs/design.md §5.2).

Recomputed from a run's logged Θ and its scenario (the main task matrix at each sampled tick), so
it can be drawn from a recording. Zero at mirrored configurations of a mirror-symmetric task:
there gradient projection does nothing and law (8)'s (N_s P)⁺ blows up.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cdtsqp.control.closed_form import null_space_leverage
from cdtsqp.run.runlog import RunLog
from cdtsqp.scenario.scenario import Scenario


def leverage_series(s: Scenario, log: RunLog, every: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], leverage [1]) at every ``every``-th tick; ∇s = Θ − Θ̄ (s = ½‖Θ − Θ̄‖²)."""
    centre = 0.5 * (s.robot.q_min + s.robot.q_max)
    ks = np.arange(0, log.ticks, max(1, every))
    out = np.empty(ks.size)
    for i, k in enumerate(ks):
        th = log.q[k]
        N, dof = s.main_matrix(th)
        V = np.linalg.svd(N)[2].T
        out[i] = null_space_leverage(V[:, dof:], th - centre)
    return ks * log.meta.dt, out


def plot_leverage(series: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> Path:
    """One line per run: the leverage over time (linear axis, 0 … 1)."""
    from cdtsqp.analysis.plots import _save, plt, style

    fig, ax = plt.subplots(figsize=(7.0, 3.0), layout="constrained")
    for i, (name, (t, v)) in enumerate(series.items()):
        ax.plot(t, v, label=name, lw=1.2, **style(i))
    ax.set(xlabel="t [s]", ylabel="|∇s·n| / ‖∇s‖ [1]", ylim=(0.0, 1.0),
           title="null-space leverage of the joint-limit gradient")
    ax.legend(loc="upper right", fontsize=7)
    return _save(fig, path)
