"""The comparison plots (matplotlib, no display): one PNG per quantity, one line per controller.

Every figure has a title, labelled axes with units and a legend. Inputs are RunLogs only, so a
plot can be redrawn from recordings. Colours follow the order of the runs, and a run's colour is
the same in every figure of a report.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import LogFormatter  # noqa: E402
import numpy as np  # noqa: E402

from cdtsqp.analysis.decimate import decimate  # noqa: E402
from cdtsqp.analysis.metrics import task_unit  # noqa: E402
from cdtsqp.run.runlog import RunLog  # noqa: E402
from cdtsqp.run.tracking import path_errors  # noqa: E402

DPI = 110
_COLORS = plt.get_cmap("tab10").colors
_STYLE = {"axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False, "axes.spines.right": False,
          "font.size": 9, "legend.fontsize": 8, "axes.titlesize": 10, "figure.titlesize": 12}


_DASHES = ("-", (0, (6, 2)), (0, (1.5, 1.5)), (0, (6, 2, 1.5, 2)))


def color(i: int):
    return _COLORS[i % len(_COLORS)]


def style(i: int) -> dict:
    """Colour and dash of run i: identical curves of two runs stay visible on top of each other."""
    return {"color": color(i), "linestyle": _DASHES[i % len(_DASHES)]}


_SUP = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


class Pow10(LogFormatter):
    """Log-axis labels ``10⁻³``, ``4×10⁻³`` in plain text: matplotlib's default (mathtext) costs
    more than drawing the curves (the same ticks are labelled; the sign is kept on symlog axes)."""

    def __call__(self, x, pos=None):
        s = super().__call__(x, pos)
        return "−" + s if s and x < 0 else s

    def _num_to_string(self, x, vmin, vmax):
        e = math.floor(math.log10(x) + 1e-9)
        m = round(x / 10.0**e)
        if e == 0:
            return str(m)
        p = f"10{str(e).translate(_SUP)}"
        return p if m == 1 else f"{m}×{p}"


def plain_log_ticks(fig) -> None:
    """Every log and symlog axis of ``fig`` labelled by :class:`Pow10` (minor ticks as matplotlib would)."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            scale = axis.get_scale()
            if scale in ("log", "symlog"):
                axis.set_major_formatter(Pow10(labelOnlyBase=scale == "symlog"))
                if scale == "log":
                    axis.set_minor_formatter(Pow10(labelOnlyBase=False))


def fixed_margins(fig, *, left: float = 0.8, right: float = 0.2, top: float = 0.6, bottom: float = 0.8,
                  hspace: float = 0.5, wspace: float = 0.25) -> None:
    """A fixed layout for a grid of panels, margins in inches (the legend below, the title above).

    Constrained layout measures every tick label of every panel at each save: on the grids of a
    report that is a third of the drawing time, for the same picture."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1 - right / w, top=1 - top / h, bottom=bottom / h,
                        hspace=hspace, wspace=wspace)


def _save(fig, path: Path) -> Path:
    """Write and close (figures are laid out by ``layout="constrained"``, not a tight bounding box)."""
    plain_log_ticks(fig)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _plot(ax, t, y, *args, **kw):
    """``ax.plot`` of a per-tick curve, min/max-decimated to ≤ 1500 points (bursts survive)."""
    t, y = decimate(t, y)
    return ax.plot(t, y, *args, **kw)


def _positive(a: np.ndarray) -> np.ndarray:
    """Values for a log axis: non-positive and non-finite values become gaps (NaN)."""
    a = np.asarray(a, dtype=float).copy()
    a[~(a > 0)] = np.nan
    return a


def _legend(ax, **kw) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


def _task_names(logs: list[RunLog]) -> list[str]:
    out: list[str] = []
    for log in logs:
        out += [t for t in log.meta.task_names if t not in out]
    return out


def plot_errors(logs: list[RunLog], path: Path, units: dict[str, str] | None = None,
                title: str = "task error norms") -> Path:
    """‖e‖ per task over time (log scale), one panel per task, tolerances dashed."""
    tasks = _task_names(logs)
    cols = 2 if len(tasks) > 1 else 1
    rows = math.ceil(len(tasks) / cols)
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(rows, cols, figsize=(6.4 * cols, 2.9 * rows), squeeze=False, sharex=True,
                                 layout="constrained")
        for ax, task in zip(axes.flat, tasks):
            unit, tol = "1", None
            for i, log in enumerate(logs):
                if task not in log.meta.task_names:
                    continue
                j = log.meta.task_names.index(task)
                unit = (units or {}).get(task) or task_unit(log.meta, task)
                tol = log.meta.tolerances[task]
                _plot(ax, log.t, _positive(log.err[:, j]), lw=1.3, label=log.meta.controller, **style(i))
            if tol is not None and math.isfinite(tol):
                ax.axhline(tol, color="0.35", ls="--", lw=1, label=f"tolerance {tol:g}")
            ax.set_yscale("log")
            ax.set_title(task)
            ax.set_ylabel(f"‖e‖ [{unit}]")
            _legend(ax, loc="upper right")
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        for ax in list(axes.flat)[len(tasks):]:
            ax.set_visible(False)
        fig.suptitle(title)
        return _save(fig, path)


def _series(logs: list[RunLog], path: Path, values, ylabel: str, title: str, log_y: bool = True,
            hlines: list[tuple[float, str]] = (), symlog: float | None = None) -> Path:
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(figsize=(9, 3.6), layout="constrained")
        for i, log in enumerate(logs):
            y = np.asarray(values(log), dtype=float)
            _plot(ax, log.t, _positive(y) if log_y and symlog is None else y, lw=1.2,
                  label=log.meta.controller, **style(i))
        for y, label in hlines:
            ax.axhline(y, color="0.35", ls="--", lw=1, label=label)
        if symlog is not None:
            ax.set_yscale("symlog", linthresh=symlog)
        elif log_y:
            ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        _legend(ax, loc="best")
        return _save(fig, path)


def plot_sigma(logs: list[RunLog], path: Path, mu: float | None = None) -> Path:
    """Intrinsic σ_min of the main task matrix over time (log scale)."""
    hl = [(mu, f"μ = {mu:g} (SRI singular region)")] if mu else []
    return _series(logs, path, lambda g: g.sigma_min, "σ_min [unit of N]",
                   "smallest intrinsic singular value of the main task matrix", hlines=hl)


def plot_damping(logs: list[RunLog], path: Path) -> Path:
    """Damping λ on the σ_min direction over time (symlog: 0 for pinv / tsvd is visible)."""
    return _series(logs, path, lambda g: g.damping, "λ [unit of N]",
                   "damping on the σ_min direction (λ_DLS, λ_SRI; 0 = none)", symlog=1e-6)


def plot_qdot(logs: list[RunLog], path: Path) -> Path:
    """Largest |q̇_j| over the joints at each tick (log scale)."""
    vmax = min(float(np.min(g.meta.v_max)) for g in logs) if logs else None
    hl = [(vmax, f"smallest velocity limit {vmax:.3g} rad/s")] if vmax else []
    return _series(logs, path, lambda g: np.abs(g.qdot).max(axis=1) if g.ticks else np.zeros(0),
                   "max_j |q̇_j| [rad/s]", "largest joint speed commanded", hlines=hl)


def plot_tick(logs: list[RunLog], path: Path) -> Path:
    """Wall time of each control tick (log scale), with a running median."""
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(figsize=(9, 3.6), layout="constrained")
        for i, log in enumerate(logs):
            y = np.asarray(log.tick_us, dtype=float)
            _plot(ax, log.t, _positive(y), color=color(i), lw=0.5, alpha=0.35)
            k = 51
            if y.size >= k:
                med = np.median(np.lib.stride_tricks.sliding_window_view(y, k), axis=1)
                _plot(ax, log.t[k // 2: k // 2 + med.size], med, color=color(i), lw=1.4,
                        label=f"{log.meta.controller} (median {np.median(y):.0f} µs)")
            else:
                ax.plot([], [], color=color(i), label=log.meta.controller)
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("tick time [µs]")
        ax.set_title("control tick wall time (kinematics → q̇; thin: every tick, bold: running median of 51)")
        _legend(ax, loc="upper right")
        return _save(fig, path)


def plot_joints(logs: list[RunLog], path: Path) -> Path:
    """Every joint's position against its limits (red bands), mechanical stops marked ×."""
    if not logs:
        raise ValueError("plot_joints needs at least one run")
    names = logs[0].meta.joint_names
    n = len(names)
    cols = math.ceil(n / 2) if n <= 14 else 7
    rows = math.ceil(n / cols)
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(rows, cols, figsize=(2.9 * cols, 2.4 * rows + 0.9), squeeze=False, sharex=True)
        fixed_margins(fig, left=0.65, bottom=0.95, hspace=0.45, wspace=0.35)
        m = logs[0].meta
        for j, ax in enumerate(axes.flat):
            if j >= n:
                ax.set_visible(False)
                continue
            lo, hi = float(m.q_min[j]), float(m.q_max[j])
            for i, log in enumerate(logs):
                _plot(ax, log.t, log.q[:, j], lw=1.2, label=log.meta.controller, **style(i))
                hit = np.flatnonzero(log.at_stop[:, j])
                hit = hit[:: max(1, hit.size // 300)]  # consecutive markers overlap: ≤ ~300 per joint
                if hit.size:
                    ax.plot(log.t[hit], log.q[hit, j], "x", color=color(i), ms=3)
            span = hi - lo
            ax.axhspan(hi, hi + 0.08 * span, color="tab:red", alpha=0.15)
            ax.axhspan(lo - 0.08 * span, lo, color="tab:red", alpha=0.15)
            ax.axhline(hi, color="tab:red", lw=0.8)
            ax.axhline(lo, color="tab:red", lw=0.8)
            ax.set_ylim(lo - 0.08 * span, hi + 0.08 * span)
            ax.set_title(names[j])
            if j % cols == 0:
                ax.set_ylabel("q [rad]")
            if j >= n - cols:
                ax.set_xlabel("time [s]")
        handles, labels = axes.flat[0].get_legend_handles_labels()
        handles.append(plt.Line2D([], [], color="tab:red", lw=4, alpha=0.3))
        labels.append("outside the joint range (× = at a mechanical stop)")
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), frameon=False)
        fig.suptitle("joint positions against their limits")
        return _save(fig, path)


def plot_tracking(logs: list[RunLog], path: Path) -> Path:
    """Position error ‖p − p_des(t)‖ [mm] of every moving target over time (docs/design.md §4.1)."""
    errs = [path_errors(log) for log in logs]
    tasks = list(dict.fromkeys(k for e in errs for k in e))
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(len(tasks), 1, figsize=(9, 3.2 * len(tasks)), squeeze=False, sharex=True,
                                 layout="constrained")
        for ax, task in zip(axes[:, 0], tasks):
            for i, (log, e) in enumerate(zip(logs, errs)):
                if task in e:
                    _plot(ax, e[task][0], _positive(1e3 * e[task][1]), lw=1.2, label=log.meta.controller,
                          **style(i))
            ax.set_yscale("log")
            ax.set_title(f"{task}: tracking error")
            ax.set_ylabel("‖p − p_des‖ [mm]")
            _legend(ax, loc="best")
        axes[-1, 0].set_xlabel("time [s]")
        return _save(fig, path)


PLOTS = ("tracking", "errors", "sigma_min", "damping", "joints", "qdot", "tick")


def comparison_plots(logs: list[RunLog], out: Path, units: dict[str, str] | None = None,
                     mu: float | None = None, prefix: str = "", which=None) -> dict[str, Path]:
    """The plots of a comparison into ``out`` (``which``: keys of PLOTS, default all); {key: png path}.

    ``tracking`` is drawn only when a run has a moving target."""
    out = Path(out)
    keys = PLOTS if which is None else tuple(which)
    unknown = [k for k in keys if k not in PLOTS]
    if unknown:
        raise ValueError(f"comparison_plots: unknown plot(s) {unknown}; known: {', '.join(PLOTS)}")
    draw = {
        "tracking": lambda p: plot_tracking(logs, p),
        "errors": lambda p: plot_errors(logs, p, units),
        "sigma_min": lambda p: plot_sigma(logs, p, mu),
        "damping": lambda p: plot_damping(logs, p),
        "joints": lambda p: plot_joints(logs, p),
        "qdot": lambda p: plot_qdot(logs, p),
        "tick": lambda p: plot_tick(logs, p),
    }
    moving = any(path_errors(log) for log in logs) if "tracking" in keys else False
    return {k: draw[k](out / f"{prefix}{k}.png") for k in PLOTS if k in keys and (k != "tracking" or moving)}
