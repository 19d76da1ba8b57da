"""Wall time of a whole `cdtsqp run` on MuJoCo: 10 s of tasks/nao_tray.yaml (2000 ticks) with logging.

Run: ``python benchmarks/bench_run.py [--spec tasks/nao_tray.yaml] [-c cf-sri -c qp-sri]
[--repeats 3]``. After start-up (imports, model loading and one warm-up run + recording, which
pay the one-time lazy imports of rerun and pyarrow), each repeat times what ``cdtsqp run`` does
per controller: the run (``cdtsqp.run.runner.run`` with the MuJoCo simulator, including
``RunLog.append`` every tick and the summary) and ``write_recording`` of its log.

Reported per controller (medians over the repeats):
- wall [s]: run + write, the figure the issue bounds (≤ 3 s);
- control tick median / p99 [µs]: the recorded tick time (kinematics to q̇, no logging, no sim);
- sim [%]: ``sim.step`` time as a share of the control time (the recorded tick times);
- log [%]: logging, ``RunLog.append`` per tick + ``write_recording`` at the end, as a share of
  the control time (target < 10 %); ``append`` and ``write`` are also given apart [ms].
On a shared machine single ticks are preempted for milliseconds (see the p99), so by default
the per-tick quantities (control, sim, append) are medians × ticks; ``--sums`` adds them up
instead. ``write`` is the median over the repeats either way.
- cli [s]: the same through the CLI in this process (``cdtsqp run SPEC --sim mujoco -c C --rrd
  PATH``, with its progress bar and summary table), for comparison.
The recordings go to new files each time (replacing an existing .rrd costs ext4 an unlink of a
few ms, which ``cdtsqp run``, writing time-stamped names, does not pay).
``sim.step`` and ``RunLog.append`` are timed by wrapping them; the wrapper's own median cost
(measured around an empty function) is subtracted.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from cdtsqp.recording.recorder import write_recording
from cdtsqp.run.runlog import RunLog
from cdtsqp.run.runner import run
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.sim import make_simulator, parse_sim_config

ROOT = Path(__file__).resolve().parents[1]
ROBUST = True  # shares from per-call medians × calls (--sums: plain sums, which carry preemptions)


class _Timed:
    """Records the wall time [ns] of each call to a wrapped callable."""

    def __init__(self, fn):
        self.fn, self.ns = fn, []

    def __call__(self, *a, **kw):
        t0 = time.perf_counter_ns()
        out = self.fn(*a, **kw)
        self.ns.append(time.perf_counter_ns() - t0)
        return out

    def total_ms(self, robust: bool) -> float:
        """Sum [ms] less the timer's own cost; ``robust``: median × calls (preemptions left out)."""
        ns = np.asarray(self.ns, dtype=float) - _OVERHEAD_NS
        return (np.median(ns) * len(ns) if robust else ns.sum()) * 1e-6


def _overhead_ns() -> float:
    """Median cost [ns] the wrapping adds to a call (timed around a function that does nothing)."""
    timed = _Timed(lambda *a: None)
    wrapped = lambda *a: timed(*a)  # noqa: E731 - the same double call as RunLog.append below
    for _ in range(20000):
        wrapped(1, 2)
    return float(np.median(timed.ns))


_OVERHEAD_NS = 0.0


def one(scenario, controller: str, sim_config, out: Path) -> dict:
    """One `cdtsqp run` of one controller: run + write_recording, with its parts timed."""
    sim = make_simulator(scenario.robot, sim_config, source=str(scenario.path))
    sim.step = step = _Timed(sim.step)
    append = _Timed(RunLog.append)
    RunLog.append = lambda self, *a: append(self, *a)  # noqa: E731 - timed for this run only
    try:
        t0 = time.perf_counter()
        res = run(scenario, controller, sim)
        t_run = time.perf_counter() - t0
    finally:
        RunLog.append = append.fn
    t0 = time.perf_counter()
    write_recording(res.log, out, model_path=scenario.robot.model_path)
    t_write = time.perf_counter() - t0
    tick = res.log.tick_us
    return dict(wall=t_run + t_write, run=t_run, write_ms=t_write * 1e3,
                append_ms=append.total_ms(ROBUST), sim_ms=step.total_ms(ROBUST),
                control_ms=float(np.median(tick) * len(tick) if ROBUST else np.sum(tick)) * 1e-3,
                ticks=res.log.ticks, tick_med=float(np.median(tick)),
                tick_p99=float(np.percentile(tick, 99)), verdict=res.summary.verdict)


def cli_wall(spec: Path, controller: str, out: Path) -> float:
    """Wall time [s] of `cdtsqp run` in this process (Typer's CliRunner)."""
    from cdtsqp.cli.main import app
    from typer.testing import CliRunner

    t0 = time.perf_counter()
    res = CliRunner().invoke(app, ["run", str(spec), "--sim", "mujoco", "-c", controller, "--rrd", str(out)])
    wall = time.perf_counter() - t0
    if res.exit_code != 0:
        raise SystemExit(f"cdtsqp run failed: {res.output}")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", type=Path, default=ROOT / "tasks" / "nao_tray.yaml")
    ap.add_argument("-c", "--controller", action="append", default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sums", action="store_true", help="shares from plain sums of the timed calls")
    args = ap.parse_args()
    global ROBUST, _OVERHEAD_NS
    ROBUST = not args.sums
    _OVERHEAD_NS = _overhead_ns()

    t0 = time.perf_counter()
    scenario = load_scenario(args.spec)
    sim_config = parse_sim_config({"type": "mujoco"}) if scenario.spec.simulator.type != "mujoco" \
        else scenario.spec.simulator
    controllers = args.controller or ["cf-sri", "qp-sri"]
    with tempfile.TemporaryDirectory() as tmp:
        short = load_scenario(args.spec)
        short.ticks = 50
        for c in controllers:  # warm-up: lazy imports, first-call costs of rerun/pyarrow/solvers
            one(short, c, sim_config, Path(tmp) / f"warm-{c}.rrd")
        startup = time.perf_counter() - t0
        print(f"{scenario.name} on MuJoCo ({sim_config.timestep * 1e3:g} ms step), {scenario.ticks} ticks "
              f"of {scenario.dt * 1e3:g} ms; start-up + warm-up {startup:.2f} s; medians of {args.repeats}")
        print(f"{'controller':10s} {'wall s':>7s} {'run s':>6s} {'cli s':>6s} {'tick med/p99 µs':>16s} "
              f"{'sim %':>6s} {'log %':>6s} {'append ms':>9s} {'write ms':>8s}  verdict")
        for c in controllers:
            rows = [one(scenario, c, sim_config, Path(tmp) / f"{c}-{i}.rrd") for i in range(args.repeats)]
            cli = [cli_wall(args.spec, c, Path(tmp) / f"cli-{c}-{i}.rrd") for i in range(args.repeats)]
            med = {k: float(np.median([r[k] for r in rows])) for k in rows[0] if k != "verdict"}
            log_pct = 100 * (med["append_ms"] + med["write_ms"]) / med["control_ms"]
            print(f"{c:10s} {med['wall']:7.2f} {med['run']:6.2f} {np.median(cli):6.2f} {med['tick_med']:7.1f} "
                  f"/{med['tick_p99']:7.1f} {100 * med['sim_ms'] / med['control_ms']:6.1f} {log_pct:6.1f} "
                  f"{med['append_ms']:9.1f} {med['write_ms']:8.1f}  {rows[-1]['verdict']}")


if __name__ == "__main__":
    main()
