"""`cdtsqp sweep` and `sweep-report`: many runs of one spec, on this machine or on Ray."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from cdtsqp.cli.common import Controllers, Spec, controller_names, user_errors
from rich.console import Console


def sweep(
    spec: Spec,
    samples: Annotated[int, typer.Option("--samples", "-n", help="number of samples (each runs every chosen controller)")],
    seed: Annotated[int, typer.Option("--seed", help="the sweep's seed: sample i's parameters come from (seed, i)")] = 0,
    controller: Controllers = None,
    out: Annotated[Optional[Path], typer.Option("--out", metavar="DIR", help="output folder (default "
                                                "logs/sweep-<spec>-seed<S>); a folder of the same sweep is resumed")] = None,
    engine: Annotated[str, typer.Option("--engine", help="local (a process pool) | ray")] = "local",
    workers: Annotated[Optional[int], typer.Option("--workers", help="processes (local) or CPUs of a local Ray "
                                                   "instance; default: one per core")] = None,
    address: Annotated[Optional[str], typer.Option("--address", help="Ray cluster address (ray://HOST:10001, "
                                                   "or auto on a cluster node); default: a local instance")] = None,
    sweep_file: Annotated[Optional[Path], typer.Option("--sweep", metavar="FILE", help="a sweep file (the fields "
                                                       "of a sweep: block) instead of the spec's sweep: block")] = None,
    record: Annotated[bool, typer.Option("--record", help="keep every run's Rerun recording in DIR/runs")] = False,
    timeout: Annotated[float, typer.Option("--timeout", help="wall time per run [s]; 0: none")] = 300.0,
    force: Annotated[bool, typer.Option("--force", help="start over in a folder that holds another sweep")] = False,
    no_report: Annotated[bool, typer.Option("--no-report", help="write results.parquet only (draw the report "
                                            "later with `cdtsqp sweep-report DIR`)")] = False,
) -> None:
    """Run SPEC for many sampled starts, targets, gains, payloads or seeds; write results.parquet and a report."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from cdtsqp.sweep.sweep import run_sweep

    console = Console(stderr=True)
    with user_errors():
        names = controller_names(controller)
        with Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[failed]}"),
                      TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=console) as bar:
            task = {"id": None}

            def progress(p) -> None:
                failed = f"{p.failed_runs} failed runs" + (f", {p.resumed} resumed" if p.resumed else "")
                if task["id"] is None:  # resumed samples start the bar (rich's speed, so the ETA, counts updates only)
                    task["id"] = bar.add_task("sweep", total=p.total, completed=p.resumed, failed=failed)
                bar.update(task["id"], completed=p.done, failed=failed)

            try:
                res = run_sweep(spec, samples, seed=seed, controllers=names, out=out, engine=engine,
                                workers=workers, address=address, record=record, timeout=timeout, sweep=sweep_file,
                                force=force, report=not no_report, progress=progress)
            except KeyboardInterrupt:  # every finished sample is on disk: the same command resumes
                bar.stop()
                console.print("interrupted: the finished samples are kept; run the same command to resume")
                raise typer.Exit(130) from None
    typer.echo(f"{res.samples} samples × {len(res.controllers)} controllers = {res.rows} rows in {res.parquet} "
               f"({res.computed} run now, {res.resumed} resumed, {res.failed_runs} failed runs, {res.seconds:.0f} s)")
    if res.report:
        typer.echo(f"report: {res.report['report.html']}  (also report.md and PNGs)")


def sweep_report(
    folder: Annotated[Path, typer.Argument(help="a sweep's output folder (holding results.parquet)", metavar="DIR")],
) -> None:
    """Rebuild a sweep's report (report.md/.html, PNGs) from its results.parquet."""
    from cdtsqp.sweep.report import sweep_report as build

    with user_errors():
        files = build(folder)
    typer.echo(f"report: {files['report.html']}  (also report.md and PNGs)")
