"""`cdtsqp compare`: one scenario under several controllers, and the report that compares them.

:func:`compare` runs a spec under the chosen controllers and :func:`write_comparison` writes into
one directory: ``report.md`` and a self-contained ``report.html``, PNG plots, ``metrics.csv`` and
``metrics.json`` (one row per controller, :mod:`cdtsqp.analysis.metrics`) and ``runs.rrd``, one Rerun
file holding every run plus an overlay (:mod:`cdtsqp.recording.bundle`). Every number in the report is
computed from the runs' logs, so the same numbers come back from the recording.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from cdtsqp.version import __version__
from cdtsqp.analysis.metrics import (
    STEADY_FRACTION,
    RunMetrics,
    csv_header,
    csv_row,
    run_metrics,
    scenario_units,
)
from cdtsqp.analysis.plots import comparison_plots
from cdtsqp.analysis.provenance import provenance
from cdtsqp.analysis.report import (
    Block,
    Bullets,
    Figure,
    Heading,
    Para,
    Table,
    fmt,
    write_report,
)
from cdtsqp.errors import InputError
from cdtsqp.recording.bundle import write_bundle
from cdtsqp.recording.paths import check_folder
from cdtsqp.run.runlog import RunLog
from cdtsqp.run.runner import RunResult, run
from cdtsqp.run.summary import summarize
from cdtsqp.scenario.scenario import Scenario, load_scenario

# progress(label, total ticks) -> on_tick(k); None = silent
Progress = Callable[[str, int], Callable[[int], None]]
BUNDLE = "runs.rrd"

FIGURE_CAPTIONS = {
    "errors": "Task error norms ‖e‖ over time, one panel per task (log scale); dashed: the task's tolerance.",
    "sigma_min": "Smallest intrinsic singular value σ_min of the main task matrix over time (log scale).",
    "damping": "Damping λ applied on the σ_min direction (symlog scale; 0 for pinv and tsvd).",
    "joints": "Joint positions against their limits (red: outside the range; × a tick at a mechanical stop).",
    "qdot": "Largest commanded joint speed max_j |q̇_j| over time (log scale).",
    "tick": "Wall time of each control tick, kinematics to q̇ (log scale).",
    "tracking": "Moving targets: position error ‖p − p_des(t)‖ against the reference path (log scale).",
}
DEFINITIONS = [
    "**converge time**: first time after which ‖e‖ ≤ tolerance until the end of the run [s]; "
    "'never' if the last tick is above it. Objectives (priority-2 tasks without tolerance) have none.",
    f"**steady-state error**: median of ‖e‖ over the last {STEADY_FRACTION:.0%} of the run, in the task's unit.",
    "**σ_min**: the smallest *intrinsic* singular value of the main task matrix N (structural zeros of "
    "unit-quaternion rows excluded), as computed by the controller at each tick.",
    "**stop events**: ticks where a joint arrives at a mechanical stop (False → True); **position "
    "violations**: ticks × joints whose command q + q̇ dt takes a joint past its range (or further past it) by "
    "more than 1e-9 rad; **velocity violations**: |q̇| > v_max + 1e-9 rad/s; **max penetration**: the farthest "
    "the measured q was outside its range (MuJoCo's soft stops and noise) [rad].",
    "**fallbacks**: ticks where the safe fallback command replaced the controller's answer.",
    "**tick time**: wall time of kinematics → CDTS → tasks → q̇, excluding the simulator and logging.",
]


def stamp() -> str:
    return datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")


def select_controllers(scenario: Scenario, names: list[str] | None, option: str = "--controllers") -> list[str]:
    """The controllers to run: ``names`` (each must be in the spec) or all the spec's."""
    known = list(scenario.spec.controllers)
    if not known:
        raise InputError(scenario.path, "controllers", "at least one controller in the spec")
    chosen = list(dict.fromkeys(names)) if names else known
    for n in chosen:
        if n not in known:
            raise InputError(option, "", f"a controller of {scenario.path}: {', '.join(known)}", repr(n))
    return chosen


def with_simulator(scenario: Scenario, sim: str | None) -> Scenario:
    """Override the spec's simulator by type (kinematic | mujoco, default parameters)."""
    if sim is None or sim == scenario.spec.simulator.type:
        return scenario
    from cdtsqp.sim import parse_sim_config

    scenario.spec.simulator = parse_sim_config({"type": sim}, "--sim", prefix="")
    return scenario


def check_output(out: Path | None, force: bool = False) -> None:
    """The checks of :func:`prepare_output` without creating anything (before any run: docs/design.md §7)."""
    if out is not None:
        _checked(Path(out), force)


def _checked(path: Path, force: bool) -> Path:
    if path.exists() and not path.is_dir():
        raise InputError("--out", "", "a directory", f"{path}, which is a file")
    if path.is_dir() and any(path.iterdir()) and not force:
        n = sum(1 for _ in path.iterdir())
        raise InputError("--out", "", "a new or empty directory (or --force to write into it)",
                         f"{path}, which exists and holds {n} entr{'y' if n == 1 else 'ies'}")
    return check_folder(path, "--out")  # a file above it, not writable


def prepare_output(out: Path | None, default: str, force: bool = False) -> Path:
    """Create the output directory; refuse a non-empty one without ``force`` and unwritable ones."""
    path = _checked(Path(out) if out is not None else Path("logs") / default, force)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", "", "a writable directory", f"{path} ({exc.strerror or exc})") from None
    check_folder(path, "--out")
    return path


def run_controllers(scenario: Scenario, names: list[str], progress: Progress | None = None,
                    label: str | None = None) -> list[RunResult]:
    """Run ``scenario`` once per controller, in order."""
    results = []
    for name in names:
        tick = progress(f"{label or scenario.name} · {name}", scenario.ticks) if progress else None
        results.append(run(scenario, name, on_tick=tick))
    return results


@dataclass
class Comparison:
    """What a comparison wrote and computed."""

    out: Path
    metrics: list[RunMetrics]
    files: dict[str, Path]
    blocks: list[Block] = field(default_factory=list)  # the report body (reused by reproduce)


_RELEVANT = {"pinv": (), "tsvd": ("threshold",), "dls": ("lambda",), "sri": ("lambda_max", "mu", "beta"),
             "none": ()}


def _params(cfg: dict[str, Any]) -> str:
    """The parameters that matter for a controller config (e.g. no λ_DLS on an SRI)."""
    if cfg.get("type") == "closed_form":
        keys = ("inversion", *_RELEVANT[cfg["inversion"]])
    elif cfg.get("type") == "qp":
        keys = ("damping", *_RELEVANT[cfg["damping"]], "solver", "priority", "limit_gain")
    else:
        keys = tuple(k for k in cfg if k != "type")
    return ", ".join(f"{k}={cfg[k]}" for k in keys if k in cfg)


def metrics_blocks(metrics: list[RunMetrics], logs: list[RunLog]) -> list[Block]:
    """The two metrics tables and the verdict list (for compare and reproduce reports)."""
    tasks: list[tuple[str, str]] = []
    for r in metrics:
        tasks += [(t.name, t.unit) for t in r.tasks if (t.name, t.unit) not in tasks]
    head = ["controller"] + [f"{n}: converged at [s] / steady ‖e‖ [{u}]" for n, u in tasks]
    rows = []
    for r in metrics:
        by = {t.name: t for t in r.tasks}
        cells = [r.controller]
        for n, _ in tasks:
            t = by.get(n)
            if t is None:
                cells.append("—")
            else:
                ct = "objective" if t.tolerance is None else ("never" if t.converge_time is None else fmt(t.converge_time, 3))
                cells.append(f"{ct} / {fmt(t.steady_state_error, 3)}")
        rows.append(cells)
    conv = Table(head, rows, "Convergence per task (tolerances in the spec).",
                 ["ok" if r.converged else "bad" for r in metrics])
    head2 = ["controller", "min σ_min", "median σ_min", "max |q̇| [rad/s]", "stop events (joints)",
             "position / velocity violations [ticks] ([joint-ticks])", "max penetration [rad]", "fallbacks [ticks]",
             "tick median / p99 [µs]"]
    rows2 = [[r.controller, fmt(r.sigma_min_min, 3), fmt(r.sigma_min_median, 3), fmt(r.qdot_max, 3),
              f"{r.stop_events}" + (f" ({', '.join(r.joints_at_stops)})" if r.joints_at_stops else ""),
              f"{r.position_violation_ticks} ({r.position_violations}) / {r.velocity_violation_ticks} "
              f"({r.velocity_violations})", fmt(r.max_penetration, 3), r.fallbacks,
              f"{fmt(r.tick_us_median, 3)} / {fmt(r.tick_us_p99, 3)}"] for r in metrics]
    safety = Table(head2, rows2, "Conditioning, limits and cost.")
    verdicts = []
    for r, log in zip(metrics, logs):
        v = (f"converged in {fmt(r.converge_time, 3)} s" if r.converged else
             "did not converge: " + ", ".join(f"{t.name} {fmt(t.final_error, 3)} > {fmt(t.tolerance, 3)}"
                                              for t in r.tasks if t.tolerance is not None and t.converge_time is None))
        if r.stopped:
            v += f" — stopped early: {r.stopped}"
        verdicts.append(f"**{r.controller}**: {v}")
    blocks = [Heading("Results", 2), conv, safety]
    cons: list[tuple[str, str]] = []
    for r in metrics:
        cons += [(c.name, c.unit) for c in r.constraints if (c.name, c.unit) not in cons]
    if cons:  # QP and closed form side by side on the spec's constraints (docs/design.md §5.7)
        head3 = ["controller", "enforces"] + [f"{n}: min margin [{u}] / violated [ticks]" for n, u in cons]
        rows3 = []
        for r in metrics:
            by = {c.name: c for c in r.constraints}
            rows3.append([r.controller, "yes" if any(c.enforced for c in r.constraints) else "no (closed form)"]
                         + [f"{fmt(by[n].min_margin, 3)} / {by[n].ticks_violated}" if n in by else "—"
                            for n, _ in cons])
        blocks.append(Table(head3, rows3, "Constraints: the smallest margin d − d_safe and the ticks below "
                                          "−1e-4 (closed-form controllers ignore constraints).",
                            ["ok" if all(c.ticks_violated == 0 for c in r.constraints) else "bad" for r in metrics]))
    return blocks + [Bullets(verdicts)]


def write_comparison(out: Path, logs: list[RunLog], *, title: str, intro: list[Block] | None = None,
                     units: dict[str, str] | None = None, mu: float | None = None,
                     model_path: Path | None = None, stopped: list[str | None] | None = None,
                     info: dict[str, Any] | None = None, plotted: list[RunLog] | None = None,
                     which: Sequence[str] | None = None, figures: Sequence[Figure] = (),
                     bundle: Callable[..., Path] | None = None) -> Comparison:
    """Plots, metrics.csv/json, runs.rrd and report.md/html for ``logs`` in ``out``.

    ``plotted``: the runs drawn in the plots (default: all; reproduce leaves out repeated noise seeds);
    ``which``: the plot keys to draw (default all, see FIGURE_CAPTIONS); ``figures``: figures already
    drawn (reproduce's paper-style figure), shown first under Plots; ``bundle``: writes runs.rrd
    (``bundle(logs, path, title, model_path) -> path``; default :func:`write_bundle`, at once)."""
    out = Path(out)
    stopped = stopped or [None] * len(logs)
    metrics = [run_metrics(log, s, units) for log, s in zip(logs, stopped)]
    plots = comparison_plots(logs if plotted is None else plotted, out, units, mu, which=which)
    header = csv_header(metrics)
    with (out / "metrics.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(csv_row(r, header) for r in metrics)
    doc = {"title": title, "cdtsqp_version": __version__, "created_utc": stamp(), **(info or {}),
           "definitions": DEFINITIONS, "controllers": [r.to_dict() for r in metrics]}
    (out / "metrics.json").write_text(json.dumps(doc, indent=2, allow_nan=False, default=_json_default),
                                      encoding="utf-8")
    rrd = (bundle or (lambda g, p, t, m: write_bundle(g, p, title=t, model_path=m)))(logs, out / BUNDLE, title,
                                                                                      model_path)
    body: list[Block] = list(intro or []) + metrics_blocks(metrics, logs) + [anomaly_table(logs)]
    body += [Heading("Plots", 2), *figures]
    body += [Figure(p, FIGURE_CAPTIONS[k]) for k, p in plots.items()]
    body += [Heading("Definitions", 2), Bullets(DEFINITIONS), Heading("Files", 2), Bullets([
        "`metrics.csv`, `metrics.json`: the tables above, one row per controller.",
        f"`{BUNDLE}`: every run as its own Rerun recording plus a `cdtsqp-compare` recording that "
        f"overlays the controllers; open with `rerun {BUNDLE}`.",
        "`*.png`: the plots" + (" (`*.svg`, `*.pdf` beside the paper-style figure)." if figures else ".")]),
        Table(["item", "value"], [[k, str(v)] for k, v in provenance(runs=len(logs)).items()], "Provenance.")]
    md, page = write_report([Heading(title, 1)] + body, out, title)
    files = {"report.md": md, "report.html": page, "metrics.csv": out / "metrics.csv",
             "metrics.json": out / "metrics.json", BUNDLE: rrd, **{f"{k}.png": p for k, p in plots.items()}}
    return Comparison(out, metrics, files, body)


def anomaly_table(logs: Sequence[RunLog], labels: Sequence[str] | None = None) -> Table:
    """Every run's anomaly flags (cdtsqp/run/anomalies.py), one row per flag; a "none" row if there are none."""
    rows = [[lab, a] for lab, log in zip(labels or [g.meta.controller for g in logs], logs)
            for a in summarize(log).anomalies]
    return Table(["run", "flag"], rows or [["—", "none"]],
                 "Anomaly flags (chattering, velocity bursts, runs ending while the error still decays): a number "
                 "resting on a flagged run deserves a second look.", ["partial"] * len(rows))


def _json_default(x: Any) -> Any:
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return str(x)


def spec_notes(path: Path) -> str:
    """The comment block at the top of a spec file (what was chosen and why), as one paragraph."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except OSError:
        return ""
    out = []
    for line in lines:
        if not line.startswith("#"):
            break
        out.append(line.lstrip("#").strip())
    return " ".join(x for x in out if x)


def scenario_intro(s: Scenario, names: list[str]) -> list[Block]:
    """Setup paragraph, the spec's own notes, and the task and controller tables of a comparison."""
    spec = s.spec
    notes = spec_notes(s.path)
    sim = spec.simulator.model_dump(mode="json")
    rows = [[n, spec.controllers[n].type, _params(spec.controllers[n].model_dump(mode="json", by_alias=True))]
            for n in names]
    tasks = [[t.name, t.primitive, t.priority, t.gain, t.weight, fmt(t.tolerance)] for t in spec.tasks]
    return [
        Para(f"{spec.description or s.name}. Robot **{s.robot.name}** ({s.robot.n} joints), simulator "
             f"**{sim.pop('type')}**" + (f" ({', '.join(f'{k}={v}' for k, v in sim.items() if v is not None)})" if sim else "") +
             f", dt = {spec.dt} s, {spec.duration} s ({s.ticks} ticks). Spec: `{s.path}`."),
        *([Para(f"From the spec: {notes}", "note")] if notes else []),
        Table(["task", "primitive", "priority", "gain K [1/s]", "weight", "tolerance"], tasks, "Tasks."),
        Table(["controller", "type", "parameters"], rows, "Controllers."),
    ]


def compare(spec: Path, controllers: list[str] | None = None, sim: str | None = None,
            out: Path | None = None, force: bool = False, progress: Progress | None = None) -> Comparison:
    """Run ``spec`` under ``controllers`` (default: all) and write the comparison to ``out``."""
    s = with_simulator(load_scenario(spec), sim)
    names = select_controllers(s, controllers)
    target = prepare_output(out, f"compare-{s.name}-{stamp()}", force)
    results = run_controllers(s, names, progress)
    mu = next((getattr(s.spec.controllers[n], "mu", None) for n in names
               if getattr(s.spec.controllers[n], "inversion", getattr(s.spec.controllers[n], "damping", "")) == "sri"),
              None)
    info = {"spec": s.name, "spec_path": str(s.path), "robot": s.robot.name, "simulator": s.spec.simulator.type,
            "dt": s.dt, "duration": s.spec.duration}
    return write_comparison(target, [r.log for r in results], title=f"Comparison: {s.name}",
                            intro=scenario_intro(s, names), units=scenario_units(s), mu=mu,
                            model_path=s.robot.model_path, stopped=[r.stopped for r in results], info=info)
