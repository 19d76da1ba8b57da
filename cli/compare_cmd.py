"""`cdtsqp compare`, `reproduce` and `bench`: reports that say which controller to trust."""

from __future__ import annotations

import json as _json
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Iterator, Optional

import typer
from cdtsqp.cli.common import Spec, Wide, controller_names, jsonable, spec_path, user_errors, wide_console
from cdtsqp.errors import InputError
from rich.console import Console
from rich.table import Table
from rich.text import Text

Out = Annotated[Optional[Path], typer.Option("--out", help="output directory (must be new or empty)")]
Force = Annotated[bool, typer.Option("--force", help="write into an output directory that is not empty")]


@contextmanager
def _progress(console: Console, total_runs: int | None = None) -> Iterator:
    """A rich progress display; yields the library's ``progress(label, ticks) -> on_tick`` hook."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console, transient=False) as bar:
        overall = bar.add_task("runs", total=total_runs) if total_runs else None
        current = {"id": None}

        def hook(label: str, ticks: int):
            if current["id"] is not None:
                bar.remove_task(current["id"])
                if overall is not None:
                    bar.advance(overall)
            tid = bar.add_task(label, total=ticks)
            current["id"] = tid

            def on_tick(k: int) -> None:
                if k % 100 == 99 or k == ticks - 1:
                    bar.update(tid, completed=k + 1)
            return on_tick

        yield hook
        if current["id"] is not None:
            bar.remove_task(current["id"])
            if overall is not None:
                bar.advance(overall)


def compare(
    spec: Spec,
    controllers: Annotated[Optional[list[str]], typer.Option(
        "--controller", "--controllers", "-c",
        help="controller name from the spec (repeat, or a,b, for several; default: all)")] = None,
    sim: Annotated[Optional[str], typer.Option("--sim", help="override the simulator: kinematic | mujoco")] = None,
    out: Out = None,
    force: Force = False,
    wide: Wide = False,
) -> None:
    """Run one spec under several controllers; write report.md/.html, plots, metrics and one .rrd."""
    from cdtsqp.analysis.compare import compare as run_compare
    from cdtsqp.analysis.compare import check_output, select_controllers, with_simulator
    from cdtsqp.scenario.scenario import load_scenario

    console = Console(stderr=True)
    with user_errors():
        names = controller_names(controllers)
        path = spec_path(spec)
        s = with_simulator(load_scenario(path), sim)
        n = len(select_controllers(s, names))  # fail before the progress bar on a bad name
        check_output(out, force)  # and on a bad --out (docs/design.md §7)
        with _progress(console, n) as hook:
            result = run_compare(path, names, sim, out, force, progress=hook)
    _print_metrics(result.metrics, wide)
    typer.echo(f"report: {result.files['report.html']}  (also report.md, metrics.csv, metrics.json, runs.rrd)")


def _print_metrics(metrics, wide: bool = False) -> None:
    from cdtsqp.analysis.report import fmt

    t = Table(title="comparison")
    for col in ("controller", "converged at [s]", "min σ_min", "max |q̇| [rad/s]", "stops", "violations [ticks]",
                "fallbacks", "tick median / p99 [µs]"):
        t.add_column(Text(col), overflow="fold")
    for r in metrics:
        t.add_row(Text(r.controller), Text(fmt(r.converge_time, 3) if r.converged else "never"),
                  Text(fmt(r.sigma_min_min, 3)), Text(fmt(r.qdot_max, 3)), Text(str(r.stop_events)),
                  Text(f"{r.position_violation_ticks} / {r.velocity_violation_ticks}"), Text(str(r.fallbacks)),
                  Text(f"{fmt(r.tick_us_median, 3)} / {fmt(r.tick_us_p99, 3)}"))
    Console(width=200 if wide else None).print(t)


def reproduce(
    out: Out = None,
    force: Force = False,
    wide: Wide = False,
    only: Annotated[Optional[list[str]], typer.Option(
        "--only", help="run only this experiment (repeat): fig2 | fig2s | fig3 | fig4 | fig5_6; "
                       "claims of the others are 'not evaluated'")] = None,
    workers: Annotated[int, typer.Option("--workers", min=1, help="processes for the runs (1: this one)")] = 2,
) -> None:
    """Run the paper's experiments (tasks/paper/) plus the QP controllers; report each claim's verdict."""
    from cdtsqp.analysis.reproduce import count_runs, select
    from cdtsqp.analysis.reproduce import reproduce as run_reproduce

    from cdtsqp.analysis.compare import check_output

    console = Console(stderr=True)
    t0 = time.perf_counter()
    with user_errors():
        exps = select(only)
        check_output(out, force)  # before the progress bar and the first run (docs/design.md §7)
        with _progress(console, count_runs(experiments=exps)) as hook:
            result = run_reproduce(out, force, progress=hook, experiments=exps, workers=workers)
    table = Table(title="the paper's claims in our runs (one row per claim sentence)")
    for col in ("#", "figure", "claim", "outcome", "value", "margin"):
        table.add_column(col)
    for c in result.claims:
        style = {"holds": "green", "does not hold": "red"}.get(c.outcome, "yellow")
        table.add_row(c.key, c.figure, Text(c.claim), Text(c.outcome, style=style),
                      "—" if c.value is None else f"{c.value:.3g}", "—" if c.margin is None else f"{c.margin:.3g}")
    Console(width=200 if wide else None).print(table)
    typer.echo(f"report: {result.files['report.html']}  ({time.perf_counter() - t0:.0f} s)")


def bench(
    specs: Annotated[Optional[list[str]], typer.Argument(
        help="task specs (YAML files, or shipped specs by name) whose own controllers to time instead of the "
             "shipped cases", metavar="[SPEC]...", show_default=False)] = None,
    robot: Annotated[Optional[list[str]], typer.Option(
        "--robot", help="nao | panda (repeat; default both); the synthetic scaling runs unless a robot is given")] = None,
    controller: Annotated[Optional[list[str]], typer.Option(
        "--controller", "-c", help="with SPEC: time only these controllers of each spec (repeat, or a,b)")] = None,
    ticks: Annotated[int, typer.Option("--ticks", min=100, help="timed ticks per case (after warm-up)")] = 2000,
    warmup: Annotated[int, typer.Option("--warmup", min=0, help="untimed ticks before each case")] = 200,
    solver: Annotated[Optional[list[str]], typer.Option(
        "--solver", help="QP solver to time (repeat; default: daqp quadprog proxqp piqp osqp clarabel)")] = None,
    json: Annotated[bool, typer.Option("--json", help="print one JSON document")] = False,
    out: Out = None,
    force: Force = False,
    wide: Wide = False,
) -> None:
    """Per-tick timing breakdown (median, p99) for NAO and the dual Panda, and its growth with size;
    or, given SPEC files, for each of their controllers as the spec writes them."""
    from cdtsqp.analysis import bench as B
    from cdtsqp.analysis.bench_report import rich_tables, write_bench
    from cdtsqp.analysis.compare import prepare_output, stamp

    console = Console(stderr=True)
    with user_errors():
        if specs and (robot or solver):
            raise InputError("--robot/--solver", "", "no SPEC (they choose the shipped cases; a SPEC's "
                             "controllers are timed as it writes them)", "SPEC given too")
        if controller and not specs:
            raise InputError("--controller", "", "a SPEC whose controllers it names", "no SPEC")
        names = controller_names(controller)
        paths = [spec_path(sp) for sp in specs or ()]
        robots = B.resolve_robots(robot) if not specs else []
        solvers = B.resolve_solvers(solver) if not specs else ()
        target = prepare_output(out, f"bench-{stamp()}", force) if out is not None else None
        with console.status("benchmarking…") as status:
            def step(label: str) -> None:
                status.update(f"benchmarking {label}…")

            result = B.run_spec_bench(paths, names, ticks=ticks, warmup=warmup, on_case=step) if specs else \
                B.run_bench(robots, ticks=ticks, warmup=warmup, scaling=not robot, solvers=solvers, on_case=step)
        files = write_bench(result, target) if target is not None else {}
    if json:
        typer.echo(_json.dumps(jsonable(result.to_dict() | {"files": {k: str(v) for k, v in files.items()}}),
                               indent=2, allow_nan=False))
        return
    wide_console(7, wide=wide).print(rich_tables(result))
    for k, v in files.items():
        typer.echo(f"{k}: {v}")
