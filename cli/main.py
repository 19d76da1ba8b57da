"""The `cdtsqp` command line (Typer). Thin: every command calls the library and formats output."""

from __future__ import annotations

import typer
from cdtsqp.cli.compare_cmd import bench, compare, reproduce
from cdtsqp.cli.inspect_cmd import inspect
from cdtsqp.cli.robots_cmd import kinematics, robots
from cdtsqp.cli.run_cmd import run, schema, tick, validate
from cdtsqp.cli.serve_cmd import serve

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="Two-arm control in the cooperative dual task-space: closed-form and QP.")
app.command()(robots)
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
