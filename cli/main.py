"""The `cdtsqp` command line (Typer). Thin: every command calls the library and formats output."""

from __future__ import annotations

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False, help=__doc__)
