"""The `cdtsqp` command line (Typer). Thin: every command calls the library and formats output.

The command modules import only typer and rich at module level (the library is imported inside
each command), so `cdtsqp --help` and `cdtsqp --version` start without numpy, pinocchio, MuJoCo,
numba or Rerun (benchmarks/bench_startup.py times them).
"""

from __future__ import annotations

from typing import Annotated

import typer
from cdtsqp.cli.compare_cmd import bench, compare, reproduce
from cdtsqp.cli.inspect_cmd import inspect
from cdtsqp.cli.robots_cmd import kinematics, robots_app
from cdtsqp.cli.run_cmd import run, schema, tick, validate
from cdtsqp.cli.serve_cmd import serve
from cdtsqp.cli.sweep_cmd import sweep, sweep_report

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help="Two-arm control in the cooperative dual task-space: closed-form and QP.")


def version() -> str:
    """The package's version (cdtsqp/version.py; a test holds it equal to pyproject.toml's)."""
    from cdtsqp.version import __version__

    return __version__


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"cdtsqp {version()}")
        raise typer.Exit()


@app.callback()
def main(
    _version: Annotated[bool, typer.Option("--version", callback=_print_version, is_eager=True,
                                           help="print the version and exit")] = False,
) -> None:
    """Two-arm control in the cooperative dual task-space: closed-form and QP."""


app.add_typer(robots_app, name="robots")
app.command()(kinematics)
app.command()(validate)
app.command()(schema)
app.command()(run)
app.command()(tick)
app.command()(inspect)
app.command()(serve)
app.command()(compare)
app.command()(reproduce)
app.command()(bench)
app.command()(sweep)
app.command("sweep-report")(sweep_report)
