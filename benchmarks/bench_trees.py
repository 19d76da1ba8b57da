"""Old tree against new tree, interleaved: the ControlStep medians of ``cdtsqp bench`` for each.

    python benchmarks/bench_trees.py OLD_DIR NEW_DIR [--robot nao] [--robot panda] [--rounds 3]

Each round runs ``cdtsqp bench --robot R --solver daqp --json`` once per tree, alternating (a
fresh process each, the tree first on PYTHONPATH), so both trees see the same phases of a noisy
machine. Prints per case the median over rounds of each tree's ControlStep median and the ratio
new/old. A tree is either layout: ``cdtsqp.cli.main`` (subpackages) or the flat ``cli.main``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table


def _entry(tree: Path) -> str:
    return "cdtsqp.cli.main" if (tree / "cdtsqp" / "analysis").is_dir() else "cli.main"


def bench_once(tree: Path, robot: str, ticks: int) -> dict[str, float]:
    """label -> ControlStep median [µs] of one ``cdtsqp bench`` run on ``tree``."""
    code = f"from {_entry(tree)} import app; app()"
    env = os.environ | {"PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", code, "bench", "--robot", robot, "--solver", "daqp",
                          "--ticks", str(ticks), "--json"], capture_output=True, text=True, env=env, check=True,
                         cwd=tree)
    doc = json.loads(out.stdout)
    return {c["controller"]: float(c["control_step"]["median"]) for c in doc["cases"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--robot", action="append", choices=["nao", "panda"])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--ticks", type=int, default=2000)
    args = ap.parse_args()
    rows = []
    for robot in args.robot or ["nao", "panda"]:
        got: dict[str, dict[str, list[float]]] = {"old": {}, "new": {}}
        for _ in range(args.rounds):
            for which in ("old", "new"):
                for label, us in bench_once(getattr(args, which).resolve(), robot, args.ticks).items():
                    got[which].setdefault(label, []).append(us)
        for label in got["new"]:
            old, new = statistics.median(got["old"][label]), statistics.median(got["new"][label])
            rows.append((robot, label, got["old"][label], got["new"][label], new / old))
    table = Table("robot", "case", "old [µs]", "new [µs]", "new/old", title="ControlStep medians, interleaved")
    for robot, label, old, new, ratio in rows:
        table.add_row(robot, label, " / ".join(f"{v:.1f}" for v in old), " / ".join(f"{v:.1f}" for v in new),
                      f"{ratio:.3f}")
    Console(width=120).print(table)


if __name__ == "__main__":
    main()
