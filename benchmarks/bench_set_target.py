"""What a target streamed every tick costs: ``ControlStep.set_target`` + tick, two trees in one process.

Run: ``python benchmarks/bench_set_target.py [OLD_TREE] [--ticks 3000] [--block 50]``.

The dual Panda of bench_peers.py (relative + absolute pose + light posture, QP-SRI soft as
shipped, K = 200 /s), its two pose targets moving (the left tool on a 10 cm circle, the hands
opening ±8 cm, made before the clock starts) and set with ``set_target`` before each tick.
Timed: the two ``set_target`` calls, and the tick (``step(Θ)``: a tree that writes the targets
into its kernels lazily does it there, so compare the sums). With OLD_TREE (another checkout),
both trees run the same episode in this process, alternating blocks of ``--block`` ticks
(bench_trees.py's ``Tree``), so both see the same phases of a noisy machine; they must end on
the same Θ. Prints the medians, their ratios, the load and the yardstick (LAPACK SVD of a
13×10 matrix, ``cdtsqp bench``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_peers import DT, panda_targets  # noqa: E402  (the problem, as the peers see it)
from bench_trees import Tree  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def episode(tree: Tree, ticks: int) -> dict:
    """The streamed dual-Panda episode in ``tree``: its ControlStep, Θ and every tick's targets."""
    with tree.active():
        import cdtsqp
        from cdtsqp import dq
        from cdtsqp.cdts.space import cdts
        from cdtsqp.robot.kinematics import arm_poses

        robot = cdtsqp.load_robot("panda_dual")
        theta = robot.q_home.copy()
        start = cdts(arm_poses(robot, theta))
        K = 1.0 / DT  # [1/s]
        tasks = [cdtsqp.PrimitiveTask("hands", "relative_pose", start.x_r, gain=K),
                 cdtsqp.PrimitiveTask("object", "absolute_pose", start.x_a, gain=K),
                 cdtsqp.PostureTask("posture", theta.copy(), gain=K, weight=1e-4)]
        step = cdtsqp.ControlStep(robot, tasks, cdtsqp.QpConfig(damping="sri", priority="soft"), DT)
        T1_0, T2_0 = robot.ee_placements(theta)
        T12_0 = T1_0.inverse() * T2_0
        refs = []
        for k in range(ticks):
            T1, T12 = panda_targets(T1_0, T12_0, k * DT)
            x1, x2 = dq.from_se3(T1), dq.from_se3(T1 * T12)
            x_r = dq.mul(dq.conj(x2), x1)
            x_r = x_r if x_r @ start.x_r >= 0 else -x_r
            refs.append((x_r, dq.mul(x2, dq.pow(x_r, 0.5))))
    return {"tree": tree, "step": step, "theta": theta, "refs": refs, "k": 0, "set": [], "tick": []}


def run(ep: dict, n: int, record: bool) -> None:
    """``n`` ticks of the episode: set both targets, tick, integrate (timed when ``record``)."""
    with ep["tree"].active():
        step, theta, clock = ep["step"], ep["theta"], time.perf_counter_ns
        for k in range(ep["k"], ep["k"] + n):
            x_r, x_a = ep["refs"][k]
            t0 = clock()
            step.set_target("hands", x_r)
            step.set_target("object", x_a)
            t1 = clock()
            res = step(theta)
            t2 = clock()
            theta = theta + DT * res.command.qdot
            if record:
                ep["set"].append((t1 - t0) * 1e-3)
                ep["tick"].append((t2 - t1) * 1e-3)
        ep["theta"], ep["k"] = theta, ep["k"] + n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", nargs="?", type=Path, help="another checkout to run beside this one")
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--block", type=int, default=50)
    args = ap.parse_args()
    trees = [Tree(ROOT)] + ([Tree(args.old)] if args.old else [])
    warm = 200
    eps = [episode(t, warm + args.ticks) for t in trees]
    with trees[0].active():
        from cdtsqp.analysis.bench import yardstick_us
        yard = yardstick_us()
    load0 = os.getloadavg()[0]
    for ep in eps:
        run(ep, warm, False)
    for b in range(0, args.ticks, args.block):
        for ep in (eps if (b // args.block) % 2 == 0 else eps[::-1]):
            run(ep, min(args.block, args.ticks - b), True)
    print(f"dual Panda, two pose targets streamed by set_target every tick, QP-SRI soft; {args.ticks} ticks, "
          f"load {load0:.1f}–{os.getloadavg()[0]:.1f}, yardstick {yard:.1f} µs")
    sums = []
    for ep in eps:
        a, b = statistics.median(ep["set"]), statistics.median(ep["tick"])
        s = statistics.median(np.add(ep["set"], ep["tick"]))
        sums.append(s)
        print(f"  {ep['tree'].root}: two set_target {a:.1f} µs, tick {b:.1f} µs, set_target + tick {s:.1f} µs "
              f"(set_target ÷ that {a / s:.3f})")
    if len(eps) == 2:
        d = float(np.abs(eps[0]["theta"] - eps[1]["theta"]).max())
        print(f"  this tree ÷ {args.old}: set_target + tick {sums[0] / sums[1]:.3f}; final Θ differ by {d:.1e} rad")


if __name__ == "__main__":
    main()
