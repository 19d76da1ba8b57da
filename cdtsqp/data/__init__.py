"""Where the shipped robot models and task specs are, in a wheel and in a source checkout.

The repository keeps them in ``robots/`` and ``tasks/`` at its top level; a wheel installs them
as package data beside this file (pyproject.toml maps ``cdtsqp.data.robots`` and
``cdtsqp.data.tasks`` to those folders).
"""

from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).resolve().parent


def shipped(kind: str) -> Path:
    """The folder of shipped ``robots`` or ``tasks``: inside the package when installed as a
    wheel, else the checkout's top-level folder of that name."""
    inside = _HERE / kind
    return inside if inside.is_dir() else _HERE.parents[1] / kind


ROBOTS_DIR: Path = shipped("robots")
TASKS_DIR: Path = shipped("tasks")
