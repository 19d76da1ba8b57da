"""The bench's tables (terminal and Markdown), its scaling plot and its files."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from rich.console import Group  # noqa: E402
from rich.table import Table  # noqa: E402

from cdtsqp.analysis.bench import STAGES, BenchResult, Case  # noqa: E402
from cdtsqp.analysis.plots import color  # noqa: E402
from cdtsqp.analysis.report import Bullets, Figure, Heading, Para, write_report  # noqa: E402
from cdtsqp.analysis.report import Table as DocTable

STAGE_LABELS = {"kinematics": "Pinocchio", "cdts": "DQ + CDTS", "tasks": "task assembly",
                "inversion": "inversion / QP build", "solver": "QP solver", "logging": "logging"}


def _cell(d: dict[str, float]) -> str:
    return f"{d['median']:.1f} / {d['p99']:.1f}"


def case_rows(cases: list[Case]) -> tuple[list[str], list[list[str]]]:
    head = (["robot", "n", "controller"] + [f"{STAGE_LABELS[s]} [µs]" for s in STAGES]
            + ["total [µs]", "ControlStep [µs]", "assembly / solver [%]", "fallbacks"])
    rows = [[c.robot, str(c.n), c.controller] + [_cell(c.stages[s]) for s in STAGES]
            + [_cell(c.total), _cell(c.control_step) if c.control_step else "—",
               f"{100 * (1 - c.solver_share):.0f} / {100 * c.solver_share:.0f}", str(c.fallbacks)]
            for c in cases]
    return head, rows


def trajectory_rows(res: BenchResult) -> tuple[list[str], list[list[str]]]:
    """The moving-target tick against the constant-target tick on the same configurations."""
    head = ["robot", "controller", "constant target [µs]", "trajectory target [µs]", "ratio of medians"]
    rows = [[r["robot"], r["controller"], _cell(r["constant"]), _cell(r["moving"]), f"{r['ratio']:.3f}"]
            for r in res.trajectory]
    return head, rows


def rich_tables(res: BenchResult) -> Group:
    """Terminal tables: the per-robot breakdown and the scaling (median / p99 in every cell)."""
    out = []
    for title, cases in (("per-tick breakdown, median / p99 [µs]", res.cases),
                         ("growth with size (synthetic dual chains), median / p99 [µs]", res.scaling)):
        if not cases:
            continue
        head, rows = case_rows(cases)
        t = Table(title=f"{title} — {res.ticks} ticks after {res.warmup} warm-up")
        for h in head:
            t.add_column(h, justify="left" if h in ("robot", "controller") else "right")
        for r in rows:
            t.add_row(*r)
        out.append(t)
    if res.trajectory:
        head, rows = trajectory_rows(res)
        t = Table(title="ControlStep with a trajectory target (a 2 cm circle, feed-forward on) against the "
                        "constant target, interleaved on the same configurations, median / p99 [µs]")
        for h in head:
            t.add_column(h, justify="left" if h in ("robot", "controller") else "right")
        for r in rows:
            t.add_row(*r)
        out.append(t)
    c = res.constraints
    if c.get("ticks"):
        t = Table(title=f"dual Panda with collision constraints ({c['spec']}, {c['controller']}, {c['pairs']} capsule "
                        f"pairs, median {c['active_pairs_median']:g} active, {c['ticks']} ticks), median / p99 [µs]")
        for h in ("tick with constraints", "tick without", "ratio of medians", "constraint rows alone"):
            t.add_column(h, justify="right")
        t.add_row(_cell(c["with"]), _cell(c["without"]), f"{c['ratio_median']:.2f}", _cell(c["rows"]))
        out.append(t)
    m = res.memory
    if m:  # (the shipped cases only)
        mem = Table(title="memory")
        mem.add_column("peak RSS of the process [MB]", justify="right")
        mem.add_column(f"Python allocation peak of one {m.get('one_run_ticks', '?')}-tick QP run [MB]", justify="right")
        mem.add_row(f"{m.get('max_rss_mb', float('nan')):.0f}", f"{m.get('python_peak_one_run_mb', float('nan')):.2f}")
        out.append(mem)
    out.append(_machine_note(res))
    return Group(*out)


def plot_scaling(res: BenchResult, path: Path) -> Path:
    """(a) total tick time vs joints per controller (p99 dashed); (b) QP-SRI stage medians, stacked."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2))
    labels = list(dict.fromkeys(c.controller for c in res.scaling))
    for i, lab in enumerate(labels):
        cs = sorted((c for c in res.scaling if c.controller == lab), key=lambda c: c.n)
        n = [c.n for c in cs]
        a.plot(n, [c.total["median"] for c in cs], "o-", color=color(i), label=f"{lab} (median)")
        a.plot(n, [c.total["p99"] for c in cs], "--", color=color(i), alpha=0.7, label=f"{lab} (p99)")
    a.set_xlabel("joints (two chains) [1]")
    a.set_ylabel("tick time [µs]")
    a.set_title("control tick time against robot size")
    a.grid(alpha=0.3)
    a.legend()
    qp = sorted((c for c in res.scaling if c.controller == labels[-1]), key=lambda c: c.n) if labels else []
    bottom = [0.0] * len(qp)
    for i, s in enumerate(STAGES):
        h = [c.stages[s]["median"] for c in qp]
        b.bar([str(c.n) for c in qp], h, bottom=bottom, color=color(i), label=STAGE_LABELS[s])
        bottom = [x + y for x, y in zip(bottom, h)]
    b.set_xlabel("joints (two chains) [1]")
    b.set_ylabel("median time per tick [µs]")
    b.set_title(f"where the time goes: {labels[-1] if labels else ''}")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _machine_note(res: BenchResult) -> str:
    m = res.machine.get("before", {})
    return (f"{m.get('cpus', '?')} CPUs, 1-min load average {m.get('load_average_1min', float('nan')):.2f} "
            f"before and {res.machine.get('load_average_1min_after', float('nan')):.2f} after (a load near the "
            f"CPU count means other processes shared the cores: p99 then shows their time slices); "
            f"Python {m.get('python', '?')}, numpy {m.get('numpy', '?')}; CPU {m.get('cpu', '?')}; yardstick "
            f"(LAPACK SVD of a fixed 13×10 matrix, median) {m.get('yardstick_svd_13x10_us', float('nan')):.1f} µs.")


def write_bench(res: BenchResult, out: Path) -> dict[str, Path]:
    """bench.json, report.md / report.html (tables) and scaling.png in ``out``."""
    out = Path(out)
    files = {"bench.json": out / "bench.json"}
    files["bench.json"].write_text(json.dumps(res.to_dict(), indent=2, allow_nan=False), encoding="utf-8")
    blocks = [Heading("cdtsqp bench", 1), Para(
        f"Median / p99 [µs] over {res.ticks} closed-loop ticks after {res.warmup} warm-up ticks (kinematic "
        "simulator), per stage of ControlStep; 'assembly / solver' splits the tick without logging between "
        "everything outside the QP solver and the solver itself. " + (
            f"The controllers of {', '.join(res.specs)} as the specs write them (kinematic simulator from each "
            "spec's start). " if res.specs else
            "NAO: tasks/nao_tray.yaml (13 rows, 10 joints); dual Panda: tasks/panda_box.yaml (relative + absolute "
            "pose, posture in the null space, 14 joints). QP cases use SRI damping on the solver named. ")
        + f"Took {res.seconds:.0f} s."),
        Para(_machine_note(res), "note")]
    head, rows = case_rows(res.cases)
    if rows:
        blocks.append(DocTable(head, rows, "Per-tick breakdown."))
    if res.trajectory:
        head, rows = trajectory_rows(res)
        blocks.append(DocTable(head, rows, "ControlStep with a trajectory target (the first absolute pose on a "
                                           "2 cm circle, 2 s period, feed-forward on) against the constant target, "
                                           "interleaved tick by tick on the same configurations."))
    if res.scaling:
        head, rows = case_rows(res.scaling)
        blocks.append(DocTable(head, rows, "Synthetic dual chains (relative + absolute pose, posture)."))
        files["scaling.png"] = plot_scaling(res, out / "scaling.png")
        blocks.append(Figure(files["scaling.png"], "Tick time against size; stage breakdown of the QP."))
    c = res.constraints
    if c.get("ticks"):
        blocks.append(DocTable(["tick with constraints", "tick without", "ratio of medians", "constraint rows alone"],
                               [[_cell(c["with"]), _cell(c["without"]), f"{c['ratio_median']:.2f}", _cell(c["rows"])]],
                               f"Dual Panda with collision constraints ({c['spec']}, {c['pairs']} capsule pairs, "
                               f"median {c['active_pairs_median']:g} active, ticks with ≥ {c['min_active']})."))
    m = res.memory
    if m:  # (the shipped cases only)
        blocks.append(Bullets([f"peak resident memory of the process: {m.get('max_rss_mb', 0):.0f} MB",
                               f"Python allocation peak of one {m.get('one_run_ticks')}-tick QP run on NAO "
                               f"(RunLog included): {m.get('python_peak_one_run_mb', 0):.2f} MB"]))
    md, page = write_report(blocks, out, "cdtsqp bench")
    files.update({"report.md": md, "report.html": page})
    return files
