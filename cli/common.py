"""What every command shares: user errors become one clear paragraph on stderr and exit code 2.

Start-up: `cdtsqp --help` imports every command module, so these modules import only typer, rich
and the standard library at module level; the library (numpy, pinocchio, MuJoCo, numba, Rerun)
is imported inside the command functions that need it.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
from rich.console import Console
from rich.markup import escape

from cdtsqp.errors import CdtsqpError

err_console = Console(stderr=True, highlight=False)


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn a CdtsqpError into 'error: …' on stderr and exit code 2 (no traceback)."""
    try:
        yield
    except CdtsqpError as exc:
        err_console.print(f"[red]error:[/red] {escape(str(exc))}", markup=True, soft_wrap=True)
        raise typer.Exit(2) from None


Spec = Annotated[str, typer.Argument(
    help="a task spec: a YAML file, or a shipped spec by name (nao_tray, paper/fig2_dls_vs_sri, ...)",
    metavar="SPEC")]
Controllers = Annotated[Optional[list[str]], typer.Option(
    "--controller", "-c", help="controller name from the spec (repeat, or a,b, for several; default: all)")]
Wide = Annotated[bool, typer.Option("--wide", help="do not fit tables to the terminal width")]


def spec_path(spec: str) -> Path:
    """The SPEC argument as a file: as given, else a shipped spec by name (SpecError if neither)."""
    from cdtsqp.data import find_spec

    return find_spec(spec)


def controller_names(values: list[str] | None, option: str = "--controller") -> list[str] | None:
    """Repeated ``-c a -c b`` and the comma form ``-c a,b`` (or both) as one list; None if none."""
    if not values:
        return None
    names = [v.strip() for value in values for v in value.split(",") if v.strip()]
    if not names:
        from cdtsqp.errors import InputError

        raise InputError(option, "", "controller names (repeat the option, or a,b)", repr(",".join(values)))
    return names


def wide_console(columns: int, stderr: bool = False, wide: bool = False) -> Console:
    """A console for a side-by-side table of ``columns`` runs.

    ``--wide`` (or output to a pipe or a file with no COLUMNS set) gets a width that fits the
    table unwrapped; otherwise the table fits the terminal (or COLUMNS), its cells folded."""
    probe = Console(stderr=stderr)
    natural = max(100, 36 + 24 * columns)
    if wide:
        return Console(stderr=stderr, width=max(natural, probe.width))
    width = None if probe.is_terminal or os.environ.get("COLUMNS") else natural
    return Console(stderr=stderr, width=width)


def jsonable(x: Any) -> Any:
    """Arrays to lists, non-finite floats to strings, so the output is strict JSON."""
    import numpy as np

    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else str(float(x))
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    return x


def print_json(doc: Any) -> None:
    typer.echo(json.dumps(jsonable(doc), indent=2, allow_nan=False))
