"""Old tree against new tree in ONE process: ControlStep medians, ticks interleaved block by block.

    python benchmarks/bench_trees.py OLD_DIR NEW_DIR [--robot nao] [--robot panda] [--ticks 4000] [--block 50]

Both checkouts are imported into the same interpreter (each tree's ``cdtsqp`` modules are swapped
into ``sys.modules`` while that tree runs), so a ControlStep of each runs the same closed-loop
episode on the kinematic simulator, alternating blocks of ``--block`` ticks. Both trees therefore
see the same phases of a noisy machine — separate processes did not (on a shared VM the same
process-level yardstick swung 2× between processes). Prints per case each tree's median tick
[µs], the ratio of medians new/old, the median and interquartile range of the per-block ratios,
and the largest joint-angle difference at the end (0 when both trees compute the same law).
A tree is either layout: subpackages (``cdtsqp/analysis``) or the flat first-wave layout.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from rich.console import Console
from rich.table import Table

SPECS = {"nao": "nao_tray.yaml", "panda": "panda_box.yaml"}
CASES = {"closed_form sri": {"type": "closed_form", "inversion": "sri"},
         "closed_form dls": {"type": "closed_form", "inversion": "dls", "lambda": 1e-2},
         "qp sri (default)": {"type": "qp", "damping": "sri"},
         "qp sri daqp": {"type": "qp", "damping": "sri", "solver": "daqp", "shortcut": False}}


class Tree:
    """One checkout imported under its own ``cdtsqp`` modules, swapped in only while it runs."""

    def __init__(self, root: Path) -> None:
        self.root, self.mods = root.resolve(), {}
        with self.active():
            if (self.root / "cdtsqp" / "analysis").is_dir():
                from cdtsqp.control.config import parse_config
                from cdtsqp.scenario.scenario import load_scenario
                from cdtsqp.sim import make_simulator
                self._step = lambda s, name: s.control_step(name)
            else:
                from cdtsqp.controller import parse_config
                from cdtsqp.runner import ControlStep
                from cdtsqp.scenario import load_scenario
                from cdtsqp.sim import make_simulator
                self._step = ControlStep
            self._load, self._parse, self._sim = load_scenario, parse_config, make_simulator

    @contextmanager
    def active(self) -> Iterator[None]:
        sys.path.insert(0, str(self.root))
        sys.modules.update(self.mods)
        try:
            yield
        finally:
            self.mods = {k: v for k, v in sys.modules.items() if k == "cdtsqp" or k.startswith("cdtsqp.")
                         or k == "cli" or k.startswith("cli.")}
            for k in self.mods:
                del sys.modules[k]
            sys.path.remove(str(self.root))

    def episode(self, robot: str, label: str) -> dict[str, Any]:
        """A ControlStep for ``label`` on the robot's shipped spec, its simulator and start state."""
        with self.active():
            s = self._load(self.root / "tasks" / SPECS[robot])
            cfg = dict(CASES[label])
            if cfg["type"] == "qp":
                cfg["priority"] = "strict" if any(t.priority == 2 for t in s.tasks) else "soft"
            s.spec.controllers[label] = self._parse(cfg)
            sim = self._sim(s.robot, {"type": "kinematic"})
            return {"step": self._step(s, label), "sim": sim, "theta": sim.reset(s.theta0), "dt": s.dt, "us": []}

    def run(self, ep: dict[str, Any], ticks: int, record: bool) -> None:
        """``ticks`` closed-loop ticks of an episode, each ControlStep call timed [µs] if ``record``."""
        with self.active():
            step, sim, dt, theta = ep["step"], ep["sim"], ep["dt"], ep["theta"]
            clock = time.perf_counter_ns
            for _ in range(ticks):
                t0 = clock()
                res = step(theta)
                t1 = clock()
                if record:
                    ep["us"].append((t1 - t0) * 1e-3)
                theta = sim.step(res.command.qdot, dt)
            ep["theta"] = theta


def compare(old: Tree, new: Tree, robot: str, label: str, ticks: int, block: int) -> tuple:
    eps = old.episode(robot, label), new.episode(robot, label)
    for tree, ep in zip((old, new), eps):
        tree.run(ep, 200, record=False)  # compile and warm both before any timing
    gc.collect()
    gc.disable()
    try:
        for i in range(ticks // block):
            order = ((old, eps[0]), (new, eps[1])) if i % 2 == 0 else ((new, eps[1]), (old, eps[0]))
            for tree, ep in order:
                tree.run(ep, block, record=True)
    finally:
        gc.enable()
    a, b = (np.asarray(ep["us"]).reshape(-1, block) for ep in eps)
    ratios = np.median(b, axis=1) / np.median(a, axis=1)
    return (np.median(a), np.median(b), np.median(b) / np.median(a), np.median(ratios),
            np.percentile(ratios, 25), np.percentile(ratios, 75), float(np.abs(eps[0]["theta"] - eps[1]["theta"]).max()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--robot", action="append", choices=list(SPECS))
    ap.add_argument("--ticks", type=int, default=4000, help="timed ticks per tree and case")
    ap.add_argument("--block", type=int, default=50, help="ticks per block before switching trees")
    args = ap.parse_args()
    old, new = Tree(args.old), Tree(args.new)
    table = Table("robot", "case", "old [µs]", "new [µs]", "new/old", "block ratios: median (IQR)",
                  "max |Δθ| [rad]", title="ControlStep medians, one process, interleaved blocks")
    for robot in args.robot or list(SPECS):
        for label in CASES:
            o, n, r, rm, q1, q3, dtheta = compare(old, new, robot, label, args.ticks, args.block)
            table.add_row(robot, label, f"{o:.1f}", f"{n:.1f}", f"{r:.3f}", f"{rm:.3f} ({q1:.3f}–{q3:.3f})",
                          f"{dtheta:.1e}")
    Console(width=130).print(table)


if __name__ == "__main__":
    main()
