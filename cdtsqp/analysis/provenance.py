"""Where a report's numbers come from: commit, versions, CPU, load, date, seeds."""

from __future__ import annotations

import os
import platform
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

from cdtsqp.version import __version__

PACKAGES = ("numpy", "scipy", "pin", "mujoco", "rerun-sdk", "qpsolvers", "daqp", "numba", "pydantic")


def _commit() -> str:
    root = Path(__file__).resolve().parents[2]
    try:
        r = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty", "--abbrev=12"],
                           capture_output=True, text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown (no git)"
    return r.stdout.strip() or "unknown (not a checkout)"


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()} × {os.cpu_count()}"
    except OSError:
        pass
    return f"{platform.processor() or platform.machine()} × {os.cpu_count()}"


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "—"


def provenance(**extra: Any) -> dict[str, Any]:
    """commit, cdtsqp and library versions, Python, CPU, load average, UTC date, plus ``extra`` (seeds, …)."""
    try:
        load = " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        load = "—"
    return {"commit": _commit(), "cdtsqp": __version__, "python": platform.python_version(),
            "packages": ", ".join(f"{p} {_version(p)}" for p in PACKAGES), "cpu": _cpu(),
            "load average (1/5/15 min)": load, "date (UTC)": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S"),
            **extra}
