"""The figures `cdtsqp reproduce` adds to each experiment's comparison (docs/design.md §7).

The paper-style figure (:mod:`cdtsqp.analysis.paper_figures`) with its caption, and the null-space
leverage of the joint-limit gradient for experiments with a free direction
(:mod:`cdtsqp.analysis.leverage`). The other comparison plots it draws are ``PLOTS``.
"""

from __future__ import annotations

from pathlib import Path

from cdtsqp.analysis.paper_figures import FORMATS, UMIN_POINTS, UminSeries, default_pairs, paper_figure
from cdtsqp.analysis.report import Figure
from cdtsqp.run.runlog import RunLog
from cdtsqp.scenario.scenario import Scenario

def plots_for(joints: bool) -> tuple[str, ...]:
    """The comparison plots reproduce draws besides the paper-style figure (which holds the main and
    secondary errors, σ_min, the damping and ‖q̇‖; per-task errors are in the tables, tick times in
    `cdtsqp bench`): moving targets' tracking, and the joints against their limits if ``joints``."""
    return ("tracking", "joints") if joints else ("tracking",)


def experiment_figure(key: str, title: str, logs: list[RunLog], tasks: tuple[list[str], list[str]],
                      mu: float | None, umin: dict[str, UminSeries], sub: Path) -> Figure:
    """``sub``/paper.png/.svg/.pdf of experiment ``key`` (cdtsqp.analysis.paper_figures) as a report figure."""
    main, sec = tasks
    names = [g.meta.controller for g in logs]
    files = paper_figure(logs, sub / "paper", title=title, main=main, secondary=sec, umin=umin, mu=mu,
                         pairs=default_pairs(names))
    diffs = ", ".join(f"{a} − {b}" for a, b in default_pairs(names)) or "none"
    return Figure(files["png"], (
        "Paper-style figure: the main-task error Σ‖e_k‖/tol_k" + (", the secondary-task error" if sec else "")
        + ", the main error's component along u_min (recomputed from the logged Θ at "
        f"≤ {UMIN_POINTS} evenly spaced ticks), "
        f"σ_min, the damping, ‖q̇‖ and the differences {diffs} (symlog). Curves min/max-decimated to ≤ 1500 "
        "points. The same figure as " + " and ".join(f"`paper.{f}`" for f in FORMATS if f != "png")
        + f" beside the PNG (in `{key}/`)."))


LEVERAGE_CAPTION = ("Null-space leverage |∇s·n|/‖∇s‖ of the joint-limit gradient (s = ½‖Θ − Θ̄‖²) along the SRI "
                    "runs, recomputed from the logged Θ: 0 means the free direction cannot move the joints toward "
                    "their centres (docs/design.md §5.2).")


def leverage_figure(s0: Scenario, logs: dict[str, RunLog], sub: Path) -> Path | None:
    """leverage.png of the spec-seed SRI runs that have a null space (9-DOF main task)."""
    from cdtsqp.analysis.leverage import leverage_series, plot_leverage

    picked = {n: g for n, g in logs.items() if n.startswith("cf-sri") and ".s" not in n and g.ticks}
    if not picked or s0.main_matrix(s0.theta0)[1] >= s0.robot.n:
        return None
    return plot_leverage({n: leverage_series(s0, g) for n, g in picked.items()}, sub / "leverage.png")
