"""What every command shares: user errors become one clear paragraph on stderr and exit code 2."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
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


def wide_console(columns: int, stderr: bool = False) -> Console:
    """A console wide enough for a side-by-side table of ``columns`` runs when output is not a
    terminal (pipes and files would otherwise wrap every cell at 80 characters)."""
    probe = Console(stderr=stderr)
    width = None if probe.is_terminal else max(100, 36 + 24 * columns)
    return Console(stderr=stderr, width=width)


def jsonable(x: Any) -> Any:
    """Arrays to lists, non-finite floats to strings, so the output is strict JSON."""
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
