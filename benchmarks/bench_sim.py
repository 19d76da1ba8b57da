"""Per-control-tick cost of the simulators on NAO (dt 5 ms): median and p99 of ``sim.step``.

Run: ``python benchmarks/bench_sim.py [--ticks 4000]``. The MuJoCo tick includes its substeps
(dt / timestep), the command integration, stop bookkeeping and reading Θ back.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cdtsqp.robot.model import load_robot
from cdtsqp.sim import make_simulator

DT = 0.005  # [s]

CASES = {
    "kinematic": {"type": "kinematic"},
    "mujoco position, 1 ms (5 substeps)": {"type": "mujoco"},
    "mujoco position, 2.5 ms (2 substeps)": {"type": "mujoco", "timestep": 0.0025},
    "mujoco position + noise + payload": {
        "type": "mujoco", "noise": {"std": 0.001}, "disturbance": {"payload": {"mass": 0.2}}},
    "mujoco velocity, 1 ms": {"type": "mujoco", "actuation": {"type": "velocity", "kv": 0.3}},
}


def bench(robot, config: dict, ticks: int) -> np.ndarray:
    """Wall time of each tick [µs] under a smooth sinusoidal command."""
    sim = make_simulator(robot, config)
    sim.reset(robot.q_home)
    phase = np.linspace(0, np.pi, robot.n)
    out = np.empty(ticks)
    for k in range(ticks):
        qdot = 0.3 * np.sin(2 * np.pi * 0.5 * k * DT + phase)  # [rad/s]
        t0 = time.perf_counter()
        sim.step(qdot, DT)
        out[k] = (time.perf_counter() - t0) * 1e6
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=4000)
    args = parser.parse_args()
    robot = load_robot("nao_h25")
    print(f"NAO H25, dt = {DT * 1e3:g} ms, {args.ticks} ticks per case")
    print(f"{'case':40s} {'median µs':>10s} {'p99 µs':>10s}")
    for name, config in CASES.items():
        bench(robot, config, 200)  # warm-up
        t = bench(robot, config, args.ticks)
        print(f"{name:40s} {np.median(t):10.1f} {np.percentile(t, 99):10.1f}")


if __name__ == "__main__":
    main()
