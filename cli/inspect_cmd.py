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
    recordings: Annotated[list[Path], typer.Argument(help="cdtsqp recordings (.rrd)")],
    json: Annotated[bool, typer.Option("--json", help="print one JSON document")] = False,
    csv: Annotated[Optional[Path], typer.Option(
        "--csv", "--out", help="export joints/tasks/controller/poses CSV files to DIR "
                               "(DIR/<file stem>/ when several recordings)", metavar="DIR")] = None,
    wide: Wide = False,
) -> None:
    """Summarise recordings: convergence, σ_min, damping, limits, timing (side by side)."""
    from cdtsqp.recording.reader import export_csv, read_recording, recording_info
    from cdtsqp.run.summary import summarize, summary_table

    err = Console(stderr=True)
    try:
        logs = [read_recording(p) for p in recordings]
        infos = [recording_info(p) for p in recordings]
        summaries = [summarize(log) for log in logs]
        exported: dict[str, list[str]] = {}
        if csv is not None:
            for p, log in zip(recordings, logs):
                out = csv if len(recordings) == 1 else csv / p.stem
                exported[str(p)] = [str(f) for f in export_csv(log, out)]
    except CdtsqpError as e:
        err.print(Text("error: ", style="red") + Text(str(e)), highlight=False)
        raise typer.Exit(2) from None
    if json:
        doc = {"recordings": [
            {"path": str(p), "summary": s.to_dict(), "info": i.to_dict(),
             "meta": log.meta.to_dict(), "events": [e._asdict() for e in log.events],
             **({"csv": exported[str(p)]} if str(p) in exported else {})}
            for p, s, i, log in zip(recordings, summaries, infos, logs)]}
        typer.echo(_json.dumps(_jsonable(doc), indent=2, allow_nan=False))
        return
    out = wide_console(len(recordings), wide=wide)
    titles = [p.name if [q.name for q in recordings].count(p.name) == 1 else str(p)
              for p in recordings]
    out.print(summary_table(summaries, titles))
    out.print(_info_table(infos))
    for p, files in exported.items():
        out.print(Text(f"CSV of {p}: {', '.join(files)}"), highlight=False)
