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


def shipped_specs() -> list[str]:
    """Names of the shipped task specs, relative to TASKS_DIR without ``.yaml``
    (``nao_tray``, ``paper/fig2_dls_vs_sri``, ...)."""
    return sorted(p.relative_to(TASKS_DIR).with_suffix("").as_posix() for p in TASKS_DIR.rglob("*.yaml"))


def find_spec(name_or_path: str | Path) -> Path:
    """A spec argument as a path: an existing file as given, else a shipped spec by name
    (``nao_tray``, ``nao_tray.yaml``, ``paper/fig2_dls_vs_sri``) under TASKS_DIR.

    Neither: a SpecError that lists the shipped names."""
    p = Path(name_or_path)
    if p.is_file() or p.is_absolute():
        return p
    for candidate in (TASKS_DIR / p, TASKS_DIR / f"{p}.yaml"):
        if candidate.is_file():
            return candidate
    from cdtsqp.errors import SpecError

    raise SpecError(p, "", f"an existing YAML spec file or a shipped spec name ({', '.join(shipped_specs())})")
