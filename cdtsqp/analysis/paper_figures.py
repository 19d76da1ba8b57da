"""One figure per experiment laid out like the paper's (§IV, Figs. 2–6), saved as PNG, SVG and PDF.

Panels (time on x): the main-task error Σ_k ‖e_k‖/tol_k, the secondary-task error (when the
experiment has one), the main error's component along u_min, σ_min, the damping on the σ_min
direction, ‖q̇‖, and difference panels for curves that overlap (e.g. qp-sri − cf-sri, SRI − DLS).
One legend for the whole figure, outside the axes. Curves are min/max-decimated
(:mod:`cdtsqp.analysis.decimate`); the figure is drawn once and written in the three formats.

The u_min component |u_minᵀ e| is what separates DLS from SRI: on that direction the DLS gain is
σ/(σ² + λ²), the SRI's σ/(σ² + λ_SRI² + β²) with λ_SRI = 0 once σ_min ≥ μ (eq. 11). It is
recomputed from the logged Θ and x_r (the tracked branch) through the scenario's main tasks, so it
can be redrawn from a recording: u_min is the left singular vector of the smallest *intrinsic*
singular value of the stacked main task matrix N (index = its intrinsic rank, docs/design.md §4).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from cdtsqp.analysis.claims import normalized
from cdtsqp.analysis.decimate import decimate
from cdtsqp.analysis.plots import DPI, _STYLE, _positive, fixed_margins, plain_log_ticks, plt, style
from cdtsqp.cdts.space import cdts
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.run.runlog import RunLog
from cdtsqp.scenario.scenario import Scenario

FORMATS = ("png", "svg", "pdf")
UMIN_POINTS = 600  # [ticks] u_min samples per run (each one kinematics + an SVD)
_REF = {"color": "0.35", "ls": "--", "lw": 1.0}


class UminSeries(NamedTuple):
    t: np.ndarray  # [s] sampled tick times
    component: np.ndarray  # |u_minᵀ e| of the stacked main error  [unit of e]
    sigma_min: np.ndarray  # intrinsic σ_min recomputed at the same ticks  [unit of N]


def umin_component(s: Scenario, log: RunLog, points: int = UMIN_POINTS) -> UminSeries:
    """|u_minᵀ e| of the main tasks at ≤ ``points`` evenly spaced ticks (every tick if the run is shorter)."""
    main = [t for t in s.tasks if t.priority == 1 and not t.derived]
    ks = np.arange(0, log.ticks, max(1, math.ceil(log.ticks / points)))
    comp, sig = np.empty(ks.size), np.empty(ks.size)
    for i, k in enumerate(ks):
        th = log.q[k]
        c = cdts(arm_poses(s.robot, th), log.x_r[k])
        terms = [t.terms(c, th) for t in main]
        N = np.vstack([t.N for t in terms])
        e = np.concatenate([t.e for t in terms])
        r = min(sum(t.dof for t in terms), s.robot.n)
        U, S, _ = np.linalg.svd(N)
        comp[i], sig[i] = abs(float(U[:, r - 1] @ e)), float(S[r - 1])
    return UminSeries(ks * log.meta.dt, comp, sig)


def default_pairs(names: Sequence[str]) -> list[tuple[str, str]]:
    """Difference panels a − b for the pairs present: QP vs its closed form, SRI vs DLS, with vs without a task."""
    want = [("qp-sri", "cf-sri"), ("cf-sri", "cf-dls"), ("cf-sri", "cf-sri-nojla"), ("cf-sri-law8", "cf-sri")]
    return [(a, b) for a, b in want if a in names and b in names]


def _line(ax, t, y, log_y: bool, **kw) -> None:
    t, y = decimate(t, np.asarray(y, dtype=float))
    ax.plot(t, _positive(y) if log_y else y, **{"lw": 1.2, **kw})


def paper_figure(logs: Sequence[RunLog], stem: Path, **kw) -> dict[str, Path]:
    """Draw the experiment's figure once (:func:`draw`) and save ``stem``.png/.svg/.pdf; {format: path}."""
    fig = draw(logs, **kw)
    plain_log_ticks(fig)
    out = {}
    try:
        for f in FORMATS:
            out[f] = Path(f"{stem}.{f}")
            fig.savefig(out[f], dpi=DPI)
    finally:
        plt.close(fig)
    return out


def draw(logs: Sequence[RunLog], *, title: str, main: Sequence[str], secondary: Sequence[str] = (),
         umin: dict[str, UminSeries] | None = None, mu: float | None = None,
         pairs: Sequence[tuple[str, str]] | None = None):
    """The matplotlib Figure (caller closes it): panels as in the module docstring, one legend.

    ``main``/``secondary``: task names summed as Σ‖e_k‖/tol_k; ``umin``: controller → its series;
    ``mu``: the SRI's μ (a reference line on σ_min); ``pairs``: (a, b) difference panels a − b."""
    names = [g.meta.controller for g in logs]
    by = dict(zip(names, logs))
    pairs = default_pairs(names) if pairs is None else [p for p in pairs if p[0] in by and p[1] in by]
    umin = umin or {}
    panels = ["main"] + (["secondary"] if secondary else []) + (["umin"] if umin else []) \
        + ["sigma", "damping", "qdot"] + [f"diff{i}" for i in range(len(pairs))]
    rows = math.ceil(len(panels) / 2)
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(rows, 2, figsize=(11.0, 2.5 * rows + 1.2), sharex=True, squeeze=False)
        fixed_margins(fig, left=0.85, right=0.2, top=0.6, bottom=0.9, hspace=0.4, wspace=0.28)
        ax = dict(zip(panels, axes.flat))
        for i, g in enumerate(logs):
            kw = {"label": g.meta.controller, **style(i)}
            _line(ax["main"], g.t, normalized(g, main), True, **kw)
            if secondary:
                _line(ax["secondary"], g.t, normalized(g, secondary), True, **kw)
            if g.meta.controller in umin:
                u = umin[g.meta.controller]
                _line(ax["umin"], u.t, u.component, True, **kw)
            _line(ax["sigma"], g.t, g.sigma_min, True, **kw)
            _line(ax["damping"], g.t, g.damping, False, **kw)
            _line(ax["qdot"], g.t, np.linalg.norm(g.qdot, axis=1) if g.ticks else np.zeros(0), True, **kw)
        for i, (a, b) in enumerate(pairs):
            A, B = by[a], by[b]
            n = min(A.ticks, B.ticks)
            d = normalized(A, main)[:n] - normalized(B, main)[:n]
            _line(ax[f"diff{i}"], A.t[:n], d, False, color="k", lw=1.0)
            ax[f"diff{i}"].axhline(0.0, **_REF)
            big = float(np.nanmax(np.abs(d))) if n and np.isfinite(d).any() else 0.0
            ax[f"diff{i}"].set_yscale("symlog", linthresh=max(1e-3 * big, 1e-12))  # signs and decades both visible
            ax[f"diff{i}"].set(title=f"difference: main error, {a} − {b}", ylabel="Δ Σ‖e_k‖/tol_k [1]")
        ax["main"].axhline(1.0, **_REF)
        ax["main"].set(yscale="log", title="main-task error (1 = one tolerance)", ylabel="Σ‖e_k‖/tol_k [1]")
        if secondary:
            ax["secondary"].axhline(1.0, **_REF)
            ax["secondary"].set(yscale="log", title="secondary-task error", ylabel="Σ‖e_k‖/tol_k [1]")
        if umin:
            ax["umin"].set(yscale="log", title="main error along u_min (the σ_min direction)",
                           ylabel="|u_minᵀ e| [unit of e]")
        if mu:
            ax["sigma"].axhline(mu, **_REF)
        ax["sigma"].set(yscale="log", title="σ_min of the main task matrix" + (f" (dashed: μ = {mu:g})" if mu else ""),
                        ylabel="σ_min [unit of N]")
        ax["damping"].set(yscale="symlog", title="damping on the σ_min direction (0 = none)", ylabel="λ [unit of N]")
        ax["damping"].set_yscale("symlog", linthresh=1e-6)
        ax["damping"].set_ylim(bottom=0.0)
        ax["qdot"].set(yscale="log", title="joint speed", ylabel="‖q̇‖ [rad/s]")
        for a in axes.flat[len(panels):]:
            a.set_visible(False)
        for a in axes[-1]:
            a.set_xlabel("time [s]")
        if len(panels) % 2:
            axes[-2, 1].xaxis.set_tick_params(labelbottom=True)
            axes[-2, 1].set_xlabel("time [s]")
        handles = [plt.Line2D([], [], lw=1.4, **style(i)) for i in range(len(logs))]
        handles.append(plt.Line2D([], [], **_REF))
        fig.legend(handles, names + ["reference (tolerance, μ, 0)"], loc="lower center",
                   ncol=min(len(handles), 5), frameon=False)
        fig.suptitle(title)
    return fig
