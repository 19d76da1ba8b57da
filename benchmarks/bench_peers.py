"""cdtsqp against its peers (pink, mink, DQ Robotics) on the same problems, in one process.

    pip install -e ".[peers]"
    python benchmarks/bench_peers.py [--ticks 2000] [--block 50] [--json]

Every library runs its own closed-loop episode of the same problem; the episodes alternate in
blocks of ``--block`` ticks, so all see the same phases of a noisy machine, and the table gives
each case's median tick [µs] and its ratio to the peer of the same problem, measured in this run.
A tick is everything a user's loop does per control period: hand this tick's targets to the
library (each in its own form, made before the clock starts), solve, and integrate the command
(pink and mink compute their kinematics when they integrate).

**Dual Panda, moving targets** (the problem pink and mink are usually benchmarked on):
cdtsqp's own dual-Panda model (robots/panda_dual.yaml) for all three — pink reads the same
Pinocchio model, mink the same MJCF — checked first: the tool poses agree to 1e-9. Left tool
point on a vertical circle (radius 0.10 m, 0.5 Hz) with a yaw of ±0.3 rad; the hands open and
close by ±8 cm along the left tool's y axis; posture toward the start with weight 1e-2; joint
position and velocity limits; daqp. pink/mink: FrameTask (left tool) + RelativeFrameTask (right
tool in the left one), costs 1, ``lm_damping`` 1, gain 1. cdtsqp: the same motion as CDTS
targets (absolute and relative pose, set each tick with ``ControlStep.set_target``), QP-SRI,
K = 1/dt = 200 /s (what gain 1 means for pink and mink), soft (one level with the posture) and strict (posture on the second level), as
shipped and with the solver run every tick. Each row also gives the left tool's RMS position
error against its moving target, so a reader sees the libraries do comparable work. One more row,
the case issue 17 sets its strict target on: ``tasks/panda_box.yaml``'s own episode under its
QP-SRI (strict, the posture on the second level; constant targets, from the spec's start and
started again every spec duration) against pink's and mink's soft tick above, same run.

**NAO tray, DQ Robotics:** the NAO's two arms as DQ Robotics modified-DH manipulators (checked
against cdtsqp's poses to 1e-9; see peers_dqrobotics.py), its
``DQ_CooperativeDualTaskSpace`` for x_r, x_a and their Jacobians, the three tasks of tasks/nao_tray.yaml
(absolute pose, relative distance, relative orientation) stacked by hand (as DQ Robotics' examples do), H = JᵀJ + λI, the velocity
box as inequality rows, its quadprog solver; against cdtsqp's QP-SRI and closed-form SRI tick on
the same two tasks and targets.
"""

from __future__ import annotations

import argparse
import gc
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peers_dqrobotics  # noqa: E402  (the NAO's DH arms and the DQ Robotics tick)

ROOT = Path(__file__).resolve().parents[1]

import cdtsqp  # noqa: E402
from cdtsqp import dq  # noqa: E402

DT = 0.005  # [s]
OMEGA = 2 * np.pi * 0.5  # [rad/s]
RADIUS, YAW, OPEN = 0.10, 0.3, 0.08  # [m], [rad], [m]


class Episode:
    """One library's closed-loop episode: ``tick(k)`` runs control period k and returns its µs."""

    name: str
    reference: bool = False  # a peer's row: the others' ratios refer to it

    def tick(self, k: int) -> float:
        raise NotImplementedError

    def left_position(self) -> np.ndarray:
        raise NotImplementedError


# ------------------------------------------------------------------------ the dual Panda problem

def panda_targets(T1_0, T12_0, t: float):
    """pinocchio SE3 targets at time t [s]: the left tool in the world, the right tool in the left."""
    import pinocchio as pin

    c, s = np.cos(OMEGA * t), np.sin(OMEGA * t)
    T1 = pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, YAW * s) @ T1_0.rotation,
                 T1_0.translation + RADIUS * np.array([c - 1.0, 0.0, s]))
    T12 = pin.SE3(T12_0.rotation, T12_0.translation + np.array([0.0, OPEN * s, 0.0]))
    return T1, T12


class CdtsqpPanda(Episode):
    def __init__(self, label: str, config: cdtsqp.QpConfig, strict: bool):
        self.name = f"cdtsqp {label}"
        self.robot = cdtsqp.load_robot("panda_dual")
        self.theta = self.robot.q_home.copy()
        start = cdtsqp.cdts(cdtsqp.arm_poses(self.robot, self.theta))
        self.x_r0 = start.x_r
        T1_0, T2_0 = self.robot.ee_placements(self.theta)
        self.T1_0, self.T12_0 = T1_0, T1_0.inverse() * T2_0
        K = 1.0 / DT  # [1/s]: pink and mink's gain 1 (the whole error in one period)
        tasks = [cdtsqp.PrimitiveTask("hands", "relative_pose", start.x_r, gain=K),
                 cdtsqp.PrimitiveTask("object", "absolute_pose", start.x_a, gain=K),
                 cdtsqp.PostureTask("posture", self.theta.copy(), gain=K, weight=1e-4, priority=2 if strict else 1)]
        self.step = cdtsqp.ControlStep(self.robot, tasks, config, DT)
        self.errors: list[float] = []

    def targets(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        T1, T12 = panda_targets(self.T1_0, self.T12_0, t)
        x1, x2 = dq.from_se3(T1), dq.from_se3(T1 * T12)
        x_r = dq.mul(dq.conj(x2), x1)
        x_r = x_r if x_r @ self.x_r0 >= 0 else -x_r  # the start's branch (docs/design.md §3.2)
        return x_r, dq.mul(x2, dq.pow(x_r, 0.5))

    def tick(self, k: int) -> float:
        x_r, x_a = self.targets(k * DT)  # this tick's reference (made before the clock starts)
        t0 = time.perf_counter_ns()
        self.step.set_target("hands", x_r)
        self.step.set_target("object", x_a)
        res = self.step(self.theta)
        self.theta = self.theta + DT * res.command.qdot
        us = (time.perf_counter_ns() - t0) * 1e-3
        T1, _ = panda_targets(self.T1_0, self.T12_0, k * DT)
        self.errors.append(float(np.linalg.norm(self.robot.ee_placements(self.theta)[0].translation - T1.translation)))
        return us


class CdtsqpScenario(Episode):
    """A shipped spec's own episode (``tasks/panda_box.yaml``: the box 10 cm up and turned, the
    posture on a strict second level), closed loop ``Θ += dt q̇`` from the spec's start, started
    again every ``duration`` of the spec so the episode never sits converged: issue 17's strict
    case, against pink's and mink's soft ``solve_ik`` on the same robot in the same run."""

    def __init__(self, spec: str, controller: str):
        from cdtsqp.scenario.scenario import load_scenario

        sc = load_scenario(ROOT / "tasks" / f"{spec}.yaml")
        self.name = f"cdtsqp tasks/{spec}.yaml {controller} (its own task)"
        self.step, self.start, self.dt = sc.control_step(controller), sc.theta0.copy(), sc.dt
        self.period = max(1, round(sc.spec.duration / sc.dt))  # [ticks]
        self.theta = self.start.copy()

    def tick(self, k: int) -> float:
        if k % self.period == 0:
            self.theta = self.start.copy()
        t0 = time.perf_counter_ns()
        res = self.step(self.theta)
        self.theta = self.theta + self.dt * res.command.qdot
        return (time.perf_counter_ns() - t0) * 1e-3


class PinkPanda(Episode):
    def __init__(self, robot: cdtsqp.Robot):
        import pink
        from pink.tasks import FrameTask, PostureTask, RelativeFrameTask

        self.name, self.reference, self.robot = "pink solve_ik (daqp)", True, robot
        model = robot.model.copy()
        model.velocityLimit[robot.v_idx] = robot.v_max
        self.conf = pink.Configuration(model, model.createData(), robot.full_q(robot.q_home))
        self.left = FrameTask(robot.ee_frames[0], position_cost=1.0, orientation_cost=1.0, lm_damping=1.0)
        self.rel = RelativeFrameTask(robot.ee_frames[1], robot.ee_frames[0], position_cost=1.0,
                                     orientation_cost=1.0, lm_damping=1.0)
        self.posture = PostureTask(cost=1e-2)
        self.posture.set_target(self.conf.q.copy())
        T1_0, T2_0 = robot.ee_placements(robot.q_home)
        self.T1_0, self.T12_0 = T1_0, T1_0.inverse() * T2_0
        self.errors: list[float] = []
        self._solve = pink.solve_ik

    def tick(self, k: int) -> float:
        T1, T12 = panda_targets(self.T1_0, self.T12_0, k * DT)
        t0 = time.perf_counter_ns()
        self.left.set_target(T1)
        self.rel.set_target(T12)
        v = self._solve(self.conf, [self.left, self.rel, self.posture], DT, solver="daqp", safety_break=False)
        self.conf.integrate_inplace(v, DT)
        us = (time.perf_counter_ns() - t0) * 1e-3
        p = self.conf.get_transform_frame_to_world(self.robot.ee_frames[0]).translation
        self.errors.append(float(np.linalg.norm(p - T1.translation)))
        return us


class MinkPanda(Episode):
    def __init__(self, robot: cdtsqp.Robot):
        import mink

        self.name, self.reference, self.robot = "mink solve_ik (daqp)", True, robot
        model = robot.mujoco_model()
        self.conf = mink.Configuration(model, robot.q_home.copy())
        e1, e2 = robot.ee_frames
        self.left = mink.FrameTask(e1, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1.0)
        self.rel = mink.RelativeFrameTask(e2, "site", e1, "site", position_cost=1.0, orientation_cost=1.0,
                                          lm_damping=1.0)
        self.posture = mink.PostureTask(model, cost=1e-2)
        self.posture.set_target(robot.q_home.copy())
        self.limits = [mink.ConfigurationLimit(model),
                       mink.VelocityLimit(model, dict(zip(robot.joint_names, robot.v_max)))]
        T1_0, T2_0 = robot.ee_placements(robot.q_home)
        self.T1_0, self.T12_0 = T1_0, T1_0.inverse() * T2_0
        self._se3 = lambda T: mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(T.rotation), T.translation)
        self.errors: list[float] = []
        self._solve = mink.solve_ik

    def tick(self, k: int) -> float:
        T1, T12 = panda_targets(self.T1_0, self.T12_0, k * DT)
        left, rel = self._se3(T1), self._se3(T12)
        t0 = time.perf_counter_ns()
        self.left.set_target(left)
        self.rel.set_target(rel)
        v = self._solve(self.conf, [self.left, self.rel, self.posture], DT, "daqp", limits=self.limits)
        self.conf.integrate_inplace(v, DT)
        us = (time.perf_counter_ns() - t0) * 1e-3
        p = self.conf.get_transform_frame_to_world(self.robot.ee_frames[0], "site").translation()
        self.errors.append(float(np.linalg.norm(p - T1.translation)))
        return us


def check_panda_models(robot: cdtsqp.Robot, mink_ep: MinkPanda, pink_ep: PinkPanda, samples: int = 50) -> float:
    """Largest tool-pose difference (rotation-matrix and position entries) between cdtsqp, pink and
    mink over random Θ within the limits; the problem is only the same if this is ≤ 1e-9."""
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(samples):
        theta = rng.uniform(robot.q_min, robot.q_max)
        ours = robot.ee_placements(theta)
        pink_ep.conf.update(robot.full_q(theta))
        mink_ep.conf.update(theta)
        for i, frame in enumerate(robot.ee_frames):
            T = ours[i].homogeneous
            P = pink_ep.conf.get_transform_frame_to_world(frame).homogeneous
            M = mink_ep.conf.get_transform_frame_to_world(frame, "site").as_matrix()
            worst = max(worst, float(np.abs(T - P).max()), float(np.abs(T - M).max()))
    pink_ep.conf.update(robot.full_q(robot.q_home))
    mink_ep.conf.update(robot.q_home.copy())
    return worst


# ------------------------------------------------------------------------------------ the run

def interleave(episodes: list[Episode], ticks: int, block: int, warmup: int = 200) -> dict[str, list[float]]:
    """Run every episode ``warmup + ticks`` ticks, alternating blocks; µs of the timed ticks."""
    out: dict[str, list[float]] = {e.name: [] for e in episodes}
    k = 0
    for e in episodes:  # first use compiles (numba) and warms every library
        for j in range(warmup):
            e.tick(j)
    k = warmup
    gc.collect()
    gc.disable()
    try:
        rotation = 0
        while k < warmup + ticks:
            order = episodes[rotation:] + episodes[:rotation]
            for e in order:
                for j in range(k, min(k + block, warmup + ticks)):
                    out[e.name].append(e.tick(j))
            k += block
            rotation = (rotation + 1) % len(episodes)
    finally:
        gc.enable()
    return out


def table_rows(episodes: list[Episode], times: dict[str, list[float]], settle: int) -> list[dict]:
    """Per case: median tick [µs], its ratio to each peer's median (same run), tracking error."""
    medians = {e.name: statistics.median(times[e.name]) for e in episodes}
    refs = [e.name for e in episodes if e.reference]
    rows = []
    for e in episodes:
        err = np.asarray(getattr(e, "errors", []), dtype=float)
        rows.append({"case": e.name, "median_us": medians[e.name], "p90_us": float(np.percentile(times[e.name], 90)),
                     "ratios": {} if e.reference else {r: medians[e.name] / medians[r] for r in refs},
                     "rms_left_mm": float(np.sqrt(np.mean(err[settle:] ** 2)) * 1e3) if err.size > settle else None})
    return rows


def print_rows(title: str, rows: list[dict], console: Console) -> None:
    refs = [r["case"] for r in rows if not r["ratios"]]
    tracked = any(r["rms_left_mm"] is not None for r in rows)
    t = Table("case", "median tick [µs]", "p90 [µs]", *(f"÷ {r.split()[0]}" for r in refs),
              *(["left tool RMS error [mm]"] if tracked else []), title=title)
    for r in rows:
        t.add_row(r["case"], f"{r['median_us']:.1f}", f"{r['p90_us']:.1f}",
                  *(f"{r['ratios'][x]:.2f}" if x in r["ratios"] else "" for x in refs),
                  *([f"{r['rms_left_mm']:.2f}" if r["rms_left_mm"] is not None else "—"] if tracked else []))
    console.print(t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--block", type=int, default=50)
    ap.add_argument("--json", action="store_true", help="print the rows as JSON instead of tables")
    args = ap.parse_args()
    console = Console(width=120)
    robot = cdtsqp.load_robot("panda_dual")
    pink_ep, mink_ep = PinkPanda(robot), MinkPanda(robot)
    agree = check_panda_models(robot, mink_ep, pink_ep)
    if agree > 1e-9:
        sys.exit(f"the peers' dual-Panda tool poses differ from cdtsqp's by {agree:.1e} (> 1e-9): not the same problem")
    soft, strict = {"damping": "sri", "priority": "soft"}, {"damping": "sri", "priority": "strict"}
    panda = [CdtsqpPanda("QP-SRI soft, as shipped", cdtsqp.QpConfig(**soft), False),
             CdtsqpPanda("QP-SRI soft, solved every tick", cdtsqp.QpConfig(**soft, shortcut=False), False),
             CdtsqpPanda("QP-SRI strict, as shipped", cdtsqp.QpConfig(**strict), True),
             CdtsqpPanda("QP-SRI strict, solved every tick", cdtsqp.QpConfig(**strict, shortcut=False), True),
             CdtsqpScenario("panda_box", "qp-sri"),
             pink_ep, mink_ep]
    times = interleave(panda, args.ticks, args.block)
    out = {"panda_pose_agreement": agree, "panda": table_rows(panda, times, settle=200)}

    nao_eps, nao_agree = peers_dqrobotics.episodes()
    if nao_agree > 1e-9:
        sys.exit(f"DQ Robotics' NAO poses differ from cdtsqp's by {nao_agree:.1e} (> 1e-9): not the same problem")
    times = interleave(nao_eps, args.ticks, args.block)
    out["nao_pose_agreement"] = nao_agree
    out["nao"] = table_rows(nao_eps, times, settle=0)
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print_rows(f"dual Panda, moving targets (poses agree to {agree:.1e})", out["panda"], console)
    print_rows(f"NAO tray, tasks/nao_tray.yaml's three tasks (poses agree to {nao_agree:.1e})", out["nao"], console)


if __name__ == "__main__":
    main()
