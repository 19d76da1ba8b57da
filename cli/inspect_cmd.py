"""`cdtsqp inspect`: read recordings back (Rerun's reader) and show their summaries side by side."""

from __future__ import annotations

import json as _json
import math
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer
from cdtsqp.cli.common import Wide, wide_console
from rich.console import Console
from rich.table import Table
from rich.text import Text

from cdtsqp.errors import CdtsqpError

if TYPE_CHECKING:  # the library (Rerun's reader) is imported inside the command (start-up time)
    from cdtsqp.recording.reader import RecordingInfo


def _jsonable(x):
    """Non-finite floats as strings ("inf", "-inf", "nan"), so the output is strict JSON."""
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def _groups(entities: list[str]) -> str:
    """Entities grouped by their first two path parts, e.g. `/plots/q (10)`."""
    counts = Counter("/".join(e.split("/")[:3]) for e in entities)
    return ", ".join(f"{g} ({c})" if c > 1 else g for g, c in counts.items())


def _info_table(infos: list[RecordingInfo]) -> Table:
    table = Table(title="recordings")
    for col in ("file", "entities", "tick", "sim_time [s]"):
        table.add_column(col, overflow="fold")
    for info in infos:
        tick, sim = info.timelines.get("tick"), info.timelines.get("sim_time")
        table.add_row(Text(info.path), Text(f"{len(info.entities)}: {_groups(info.entities)}"),
                      f"{tick[0]:.0f} … {tick[1]:.0f}" if tick else "—",
                      f"{sim[0]:.4g} … {sim[1]:.4g}" if sim else "—")
    return table


def inspect(
    recordings: Annotated[list[Path], typer.Argument(help="cdtsqp recordings (.rrd; a compare bundle counts each run)")],
    json: Annotated[bool, typer.Option("--json", help="print one JSON document")] = False,
    csv: Annotated[Optional[Path], typer.Option(
        "--csv", "--out", help="export joints/tasks/controller/poses CSV files to DIR "
                               "(DIR/<file stem>/ when several runs)", metavar="DIR")] = None,
    force: Annotated[bool, typer.Option("--force", help="replace CSV files that already exist")] = False,
    wide: Wide = False,
) -> None:
    """Summarise recordings: convergence, σ_min, damping, limits, timing (side by side)."""
    from cdtsqp.recording.bundle import read_bundle
    from cdtsqp.recording.paths import check_files, check_folder
    from cdtsqp.recording.reader import CSV_FILES, export_csv, recording_info
    from cdtsqp.run.summary import summarize, summary_table

    err = Console(stderr=True)
    try:
        if csv is not None:
            check_folder(csv, "--csv")  # before reading anything (docs/design.md §7)
        # every run of each file: a bundle (compare's runs.rrd) holds one per controller
        runs = [(p, i, log) for p in recordings for i, log in enumerate(read_bundle(p))]
        infos = [recording_info(p) for p in recordings]
        summaries = [summarize(log) for _, _, log in runs]
        bundled = {p for p, i, _ in runs if i > 0}
        labels = [f"{p.stem}-{log.meta.controller}" if p in bundled else p.stem for p, _, log in runs]
        dirs = [csv if len(runs) == 1 else csv / label for label in labels] if csv is not None else []
        if dirs:
            check_files([d / f for d in dirs for f in CSV_FILES], "--csv", force)
        exported: dict[int, list[str]] = {}
        for j, d in enumerate(dirs):
            exported[j] = [str(f) for f in export_csv(runs[j][2], d)]
    except CdtsqpError as e:
        err.print(Text("error: ", style="red") + Text(str(e)), highlight=False)
        raise typer.Exit(2) from None
    if json:
        info_of = dict(zip(recordings, infos))
        doc = {"recordings": [
            {"path": str(p), **({"run": i} if p in bundled else {}), "summary": s.to_dict(),
             "info": info_of[p].to_dict(), "meta": log.meta.to_dict(), "events": [e._asdict() for e in log.events],
             **({"csv": exported[j]} if j in exported else {})}
            for j, ((p, i, log), s) in enumerate(zip(runs, summaries))]}
        typer.echo(_json.dumps(_jsonable(doc), indent=2, allow_nan=False))
        return
    out = wide_console(len(runs), wide=wide)
    names = [p.name for p, _, _ in runs]
    titles = [(f"{p.name} · {log.meta.controller}" if p in bundled
               else p.name if names.count(p.name) == 1 else str(p)) for p, _, log in runs]
    out.print(summary_table(summaries, titles))
    out.print(_info_table(infos))
    for t, (_, _, log) in zip(titles, runs):
        if log.meta.incomplete:
            out.print(Text(f"INCOMPLETE {t}: {log.meta.incomplete_reason or 'the run was cut short'}",
                           style="yellow"), highlight=False, soft_wrap=True)
    for j, files in exported.items():
        out.print(Text(f"CSV of {titles[j]}: {', '.join(files)}"), highlight=False)
