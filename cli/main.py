"""The `cdtsqp` command line (Typer). Thin: every command calls the library and formats output."""

from __future__ import annotations

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False, help=__doc__)
from cli.inspect_cmd import inspect; app.command("inspect")(inspect)  # noqa: E402,E702
