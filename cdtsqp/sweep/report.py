"""A sweep's report, rebuilt from its Parquet file alone: success rates with Wilson intervals,
distributions per controller, and failure maps over the varied parameters.

``sweep_report(DIR)`` reads ``DIR/results.parquet`` and writes ``report.md``, a self-contained
``report.html`` and PNGs into DIR (``cdtsqp sweep-report DIR``). A run succeeds when it ran to the
end and every task converged (the ``success`` column).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cdtsqp.analysis.plots import DPI, color  # noqa: E402
from cdtsqp.analysis.report import Bullets, Figure, Heading, Para, Table, fmt, write_report  # noqa: E402
from cdtsqp.errors import InputError  # noqa: E402
from cdtsqp.sweep.rows import FAILURES, PARAM_PREFIX  # noqa: E402
from cdtsqp.sweep.store import PARQUET  # noqa: E402

Z95 = 1.959963984540054  # the normal quantile of a two-sided 95 % interval
MAP_PARAMS = 9  # failure maps drawn for at most this many varied parameters (the most telling)
MAP_BINS = 8
# (column, label with unit, log axis) of the distributions
DISTRIBUTIONS = (("converge_time", "convergence time [s]", False), ("sigma_min_min", "min σ_min [unit of N]", True),
                 ("qdot_max", "max |q̇| [rad/s]", True), ("position_violations_total", "position violations [ticks]", False),
                 ("velocity_violations_total", "velocity violations [ticks]", False),
                 ("tick_us_median", "tick time, median of the run [µs]", True))


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a success rate k/n (a 95 % interval by default); (0, 1) for n = 0."""
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, mid - half), min(1.0, mid + half)


def read_results(folder: str | Path) -> dict[str, np.ndarray]:
    """The Parquet file of a sweep folder as numpy columns (InputError if it is missing or unreadable)."""
    path = Path(folder) / PARQUET
    if not path.is_file():
        raise InputError(str(folder), "", f"a sweep folder holding {PARQUET} (run `cdtsqp sweep` first)")
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 -- any reader failure is a bad file
        raise InputError(str(path), "", "a Parquet file written by `cdtsqp sweep`", f"{type(exc).__name__}: {exc}") from None
    cols = {n: np.asarray(table.column(n).to_pylist(), dtype=object) for n in table.column_names}
    if not {"controller", "success", "ok"} <= set(cols):
        raise InputError(str(path), "", "the columns of a sweep (controller, success, ok, ...)")
    return cols


def _num(a: np.ndarray) -> np.ndarray:
    return np.array([np.nan if v is None or isinstance(v, str) else float(v) for v in a])


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def rates(cols: dict[str, np.ndarray]) -> list[dict]:
    """Per controller: runs, successes, the rate and its Wilson interval, and failure counts."""
    out = []
    for c in dict.fromkeys(cols["controller"]):
        m = cols["controller"] == c
        n, k = int(m.sum()), int(np.sum(cols["success"][m].astype(bool)))
        lo, hi = wilson(k, n)
        fail = cols.get("failure", np.full(len(m), None))[m]
        row = {"controller": c, "runs": n, "successes": k, "rate": k / n if n else 0.0, "lo": lo, "hi": hi,
               "failures": {f: int(np.sum(fail == f)) for f in FAILURES}}
        for col in ("stop_events_total", "position_violations_total", "velocity_violations_total", "fallbacks"):
            v = _num(cols[col][m]) if col in cols else np.full(n, np.nan)
            row[col] = int(np.sum(v > 0))
        t = _num(cols["tick_us_median"][m]) if "tick_us_median" in cols else np.full(n, np.nan)
        row["tick_us"] = float(np.nanmedian(t)) if np.isfinite(t).any() else None
        out.append(row)
    return out


def _plot_rates(rs: list[dict], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(max(4.0, 0.9 * len(rs) + 2), 3.2), layout="constrained")
    x = np.arange(len(rs))
    r = np.array([d["rate"] for d in rs])
    err = np.array([[d["rate"] - d["lo"] for d in rs], [d["hi"] - d["rate"] for d in rs]])
    ax.bar(x, r, color=[color(i) for i in range(len(rs))], alpha=0.8)
    ax.errorbar(x, r, yerr=err, fmt="none", ecolor="black", capsize=4)
    ax.set_xticks(x, [d["controller"] for d in rs], rotation=30, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate [1]")
    ax.set_title("success rate per controller (95 % Wilson interval)")
    return _save(fig, path)


def _plot_distributions(cols, names: list[str], path: Path) -> Path | None:
    """One box plot per quantity of DISTRIBUTIONS, one box per controller (runs that have a value)."""
    shown = [d for d in DISTRIBUTIONS if d[0] in cols]
    if not shown:
        return None
    ncol = min(3, len(shown))
    nrow = math.ceil(len(shown) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(max(3.4, 0.7 * len(names) + 1.6) * ncol, 2.9 * nrow),
                             squeeze=False)
    for ax, (col, label, log) in zip(axes.flat, shown):
        data = []
        for c in names:
            v = _num(cols[col][cols["controller"] == c])
            data.append(v[np.isfinite(v) & ((v > 0) if log else True)])
        if any(d.size for d in data):
            ax.boxplot([d if d.size else [np.nan] for d in data])
            if log:
                ax.set_yscale("log")
        else:
            ax.text(0.5, 0.5, "no run has a value", transform=ax.transAxes, ha="center", va="center")
            ax.set_xlim(0.5, len(names) + 0.5)
        ax.set_xticks(np.arange(1, len(names) + 1), names, rotation=30, ha="right", fontsize=7)
        ax.set_title(label, fontsize=9)
    for ax in list(axes.flat)[len(shown):]:
        ax.axis("off")
    fig.subplots_adjust(hspace=0.7, wspace=0.35)
    fig.suptitle("distributions per controller (runs that have a value; log axes drop zeros)")
    return _save(fig, path)


def _telling(cols, params: list[str]) -> list[str]:
    """The varied numeric parameters, most telling first: the largest spread of failure rate
    between the lower and the upper half of the parameter's values (over every controller)."""
    fail = ~cols["success"].astype(bool)
    scored = []
    for p in params:
        v = _num(cols[p])
        ok = np.isfinite(v)
        if ok.sum() < 4 or np.ptp(v[ok]) == 0:
            continue
        med = np.median(v[ok])
        lo, hi = fail[ok & (v <= med)], fail[ok & (v > med)]
        scored.append((abs((lo.mean() if lo.size else 0) - (hi.mean() if hi.size else 0)), p))
    return [p for _, p in sorted(scored, key=lambda t: -t[0])]


def _plot_failure_maps(cols, names: list[str], params: list[str], path: Path) -> Path | None:
    """Failure rate against each parameter (binned), one line per controller."""
    if not params:
        return None
    k = len(params)
    ncol = min(3, k)
    nrow = math.ceil(k / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.7 * nrow), squeeze=False)
    fail = ~cols["success"].astype(bool)
    for ax, p in zip(axes.flat, params):
        v = _num(cols[p])
        edges = np.unique(np.quantile(v[np.isfinite(v)], np.linspace(0, 1, MAP_BINS + 1)))
        for i, c in enumerate(names):
            m = (cols["controller"] == c) & np.isfinite(v)
            idx = np.clip(np.searchsorted(edges, v[m], side="right") - 1, 0, max(len(edges) - 2, 0))
            centers, rate = [], []
            for b in range(max(len(edges) - 1, 1)):
                sel = idx == b
                if sel.any():
                    centers.append(v[m][sel].mean())
                    rate.append(fail[m][sel].mean())
            ax.plot(centers, rate, marker="o", ms=3, color=color(i), label=c)
        ax.set_xlabel(p.removeprefix(PARAM_PREFIX))
        ax.set_ylabel("failure rate [1]")
        ax.set_ylim(-0.05, 1.05)
    for ax in list(axes.flat)[k:]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.subplots_adjust(hspace=0.55, wspace=0.4)
    fig.suptitle("failure rate over the varied parameters (binned by quantiles)")
    return _save(fig, path)


def _plot_failure_scatter(cols, names: list[str], px: str, py: str, path: Path) -> Path:
    """Each run at its two most telling parameters, marked by success or failure, per controller."""
    ncol = min(3, len(names))
    nrow = math.ceil(len(names) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.4 * ncol, 3.0 * nrow), squeeze=False)
    x, y, ok = _num(cols[px]), _num(cols[py]), cols["success"].astype(bool)
    for ax, c in zip(axes.flat, names):
        m = cols["controller"] == c
        ax.scatter(x[m & ok], y[m & ok], s=8, c="tab:green", label="success")
        ax.scatter(x[m & ~ok], y[m & ~ok], s=14, c="tab:red", marker="x", label="failure")
        ax.set_title(c)
        ax.set_xlabel(px.removeprefix(PARAM_PREFIX))
        ax.set_ylabel(py.removeprefix(PARAM_PREFIX))
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.subplots_adjust(hspace=0.45, wspace=0.35)
    fig.suptitle("where the runs fail")
    return _save(fig, path)


def sweep_report(folder: str | Path) -> dict[str, Path]:
    """report.md, report.html and the PNGs of the sweep in ``folder``, from its Parquet file."""
    folder = Path(folder)
    cols = read_results(folder)
    names = list(dict.fromkeys(cols["controller"]))
    rs = rates(cols)
    samples = len(set(cols["sample"])) if "sample" in cols else len(cols["controller"]) // max(len(names), 1)
    blocks = [Heading("Sweep", 1),
              Para(f"{samples} samples × {len(names)} controllers = {len(cols['controller'])} runs, from "
                   f"`{PARQUET}`. A run **succeeds** when it ran to the end and every task converged "
                   "(final error below its tolerance from some tick on). Intervals: 95 % Wilson score.")]
    blocks.append(Table(
        ["controller", "runs", "success", "rate [95 % CI]", *FAILURES, "hit a stop", "position viol.",
         "velocity viol.", "fallbacks", "tick median [µs]"],
        [[d["controller"], d["runs"], d["successes"], f"{d['rate']:.3f} [{d['lo']:.3f}, {d['hi']:.3f}]",
          *(d["failures"][f] for f in FAILURES), d["stop_events_total"], d["position_violations_total"],
          d["velocity_violations_total"], d["fallbacks"], fmt(d["tick_us"], 3)] for d in rs],
        caption="per controller: runs, successes, failed runs by kind, and runs with at least one stop, "
                "violation or fallback"))
    blocks.append(Figure(_plot_rates(rs, folder / "success.png"), "success rate per controller, 95 % Wilson interval"))
    blocks.append(Heading("Distributions"))
    dist = _plot_distributions(cols, names, folder / "distributions.png")
    if dist is not None:
        blocks.append(Figure(dist, ", ".join(label for col, label, _ in DISTRIBUTIONS if col in cols)))
    params = [c for c in cols if c.startswith(PARAM_PREFIX)]
    telling = _telling(cols, params)
    blocks.append(Heading("Failure maps"))
    if telling:
        blocks.append(Bullets([f"`{p.removeprefix(PARAM_PREFIX)}`" for p in telling[:MAP_PARAMS]]))
        blocks.append(Figure(_plot_failure_maps(cols, names, telling[:MAP_PARAMS], folder / "failure_maps.png"),
                             "failure rate per controller over the most telling varied parameters"))
        if len(telling) >= 2:
            blocks.append(Figure(_plot_failure_scatter(cols, names, telling[0], telling[1], folder / "failure_scatter.png"),
                                 f"runs at `{telling[0].removeprefix(PARAM_PREFIX)}` × "
                                 f"`{telling[1].removeprefix(PARAM_PREFIX)}`: success or failure"))
    else:
        blocks.append(Para("No numeric parameter varied over more than a few values.", "note"))
    md, html = write_report(blocks, folder, "cdtsqp sweep")
    return {"report.md": md, "report.html": html}
