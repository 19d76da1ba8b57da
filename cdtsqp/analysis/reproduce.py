"""`cdtsqp reproduce`: the paper's experiments (tasks/paper/), one verdict per claim sentence.

Each experiment is one spec with the paper's parameters (§IV) and a target checked by a bounded
IK (``reach:``, recomputed here). ``reproduce`` adds to it: a QP-SRI twin (same damping, the
solver on every tick), the variants a claim needs (the null-space task removed, ``-nojla``; the
paper's law (8) as written, ``-law8``) and, for MuJoCo runs, the same controllers over several
noise seeds (``<name>.s<seed>``). Every experiment gets a full comparison directory
(:mod:`cdtsqp.analysis.compare`); the top-level report opens with the claims table
(:mod:`cdtsqp.analysis.claims`), each row computed from the runs' logs, then anomaly flags,
the target checks and a provenance block.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

from cdtsqp.analysis import claims as C
from cdtsqp.analysis.compare import (
    Comparison,
    Progress,
    prepare_output,
    scenario_intro,
    stamp,
    write_comparison,
)
from cdtsqp.analysis.metrics import scenario_units
from cdtsqp.analysis.pool import Done, Job, bundle_writer, run_jobs
from cdtsqp.analysis.provenance import provenance
from cdtsqp.analysis.reproduce_figures import LEVERAGE_CAPTION, experiment_figure, leverage_figure, plots_for
from cdtsqp.analysis.report import Figure, Heading, Para, Table, write_report
from cdtsqp.control.config import ClosedFormConfig, parse_config
from cdtsqp.data import TASKS_DIR
from cdtsqp.errors import InputError, SpecError
from cdtsqp.run.runlog import RunLog
from cdtsqp.run.summary import summarize
from cdtsqp.scenario.scenario import Scenario, build_scenario, check_initial_limits
from cdtsqp.scenario.spec import Spec, TaskSpec, load_spec
from cdtsqp.version import __version__

PAPER_DIR = TASKS_DIR / "paper"
NOJLA, LAW8 = "-nojla", "-law8"


@dataclass(frozen=True)
class Experiment:
    key: str  # directory name in the output
    spec: str  # file in tasks/paper/
    title: str
    without: str | None = None  # a task also run removed (controllers suffixed -nojla)
    law8: str | None = None  # a secondary task also run as the paper's joint_limits task, law (8) (-law8)
    law8_controllers: tuple[str, ...] = ("cf-sri",)
    seeds: tuple[int, ...] = ()  # extra noise seeds (MuJoCo), for the controllers below
    seeded: tuple[str, ...] = ()
    joints: bool = True  # draw joints.png (the experiments where limits matter: Figs. 3–6)


EXPERIMENTS = (
    Experiment("fig2", "fig2_dls_vs_sri.yaml", "Fig. 2: DLS vs SRI (and a λ_DLS sweep), error norm", joints=False),
    Experiment("fig2s", "fig2_mirrored_singular.yaml", "A true singularity: pinv vs tsvd, DLS, SRI (mirrored target)", joints=False),
    Experiment("fig3", "fig3_priority.yaml", "Fig. 3: pinv / tsvd vs DLS vs SRI under the priority law (9–10)"),
    Experiment("fig4", "fig4_physical.yaml", "Fig. 4: the physical setup (MuJoCo, noise, push, a carried 0.1 kg tray): error norm and σ_min",
               law8="joint_centre", seeds=(2, 3, 4, 5), seeded=("cf-dls", "cf-sri", "qp-sri")),
    Experiment("fig5_6", "fig5_6_joint_limits.yaml", "Fig. 5–6: with and without null-space joint-limit avoidance",
               without="joint_centre", law8="joint_centre", seeds=(2, 3, 4, 5),
               seeded=("cf-sri", f"cf-sri{NOJLA}")),
)


def with_qp_twin(spec: Spec) -> Spec:
    """The spec plus ``qp-sri`` mirroring its closed-form SRI (strict if it has secondary tasks), shortcut off."""
    spec = spec.model_copy(deep=True)
    strict = any(t.priority == 2 for t in spec.tasks)
    cfg = spec.controllers.get("cf-sri")
    if isinstance(cfg, ClosedFormConfig) and "qp-sri" not in spec.controllers:
        spec.controllers["qp-sri"] = parse_config({
            "type": "qp", "damping": "sri", "lambda_max": cfg.lambda_max, "mu": cfg.mu, "beta": cfg.beta,
            "priority": "strict" if strict else "soft", "shortcut": False})
    return spec


def _keep(spec: Spec, names: tuple[str, ...] | None, suffix: str) -> dict:
    return {f"{n}{suffix}": c for n, c in spec.controllers.items() if names is None or n in names}


def without_task(spec: Spec, task: str, path: Path) -> Spec:
    """The spec with one task removed and every controller renamed ``<name>-nojla``."""
    if task not in [t.name for t in spec.tasks]:
        raise SpecError(path, "tasks", f"a task named {task!r} (the experiment removes it in a second run)")
    spec = spec.model_copy(deep=True)
    spec.tasks = [t for t in spec.tasks if t.name != task]
    spec.controllers = _keep(spec, None, NOJLA)
    return spec


def as_law8(spec: Spec, task: str, names: tuple[str, ...], path: Path) -> Spec:
    """The spec with secondary task ``task`` replaced by the paper's joint_limits task (law 8), same gain."""
    old = next((t for t in spec.tasks if t.name == task), None)
    if old is None:
        raise SpecError(path, "tasks", f"a task named {task!r} (the experiment replaces it by joint_limits)")
    spec = spec.model_copy(deep=True)
    new = TaskSpec(name="joint_limits", primitive="joint_limits", gain=old.gain, priority=2)
    spec.tasks = [new if t.name == task else t for t in spec.tasks]
    spec.controllers = _keep(spec, names, LAW8)
    return spec


def with_seed(spec: Spec, seed: int, names: tuple[str, ...]) -> Spec:
    spec = spec.model_copy(deep=True)
    spec.simulator = spec.simulator.model_copy(update={"seed": seed})
    spec.controllers = {f"{n}.s{seed}": c for n, c in spec.controllers.items() if n in names}
    return spec


def scenarios(exp: Experiment, directory: Path = PAPER_DIR) -> list[Scenario]:
    """The experiment's scenarios: the spec with its QP twin, its variants, its extra seeds."""
    path = directory / exp.spec
    spec = with_qp_twin(load_spec(path))
    specs = [spec]
    if exp.without:
        specs.append(without_task(spec, exp.without, path))
    if exp.law8:
        specs.append(as_law8(spec, exp.law8, exp.law8_controllers, path))
    if spec.simulator.type == "mujoco":
        for seed in exp.seeds:
            for s in list(specs[:2] if exp.without else specs[:1]):
                picked = tuple(n for n in s.controllers if n in exp.seeded)
                if picked:
                    specs.append(with_seed(s, seed, picked))
    out = [build_scenario(s, path) for s in specs if s.controllers]
    check_initial_limits(out[0])  # as load_scenario does for every spec file
    return out


def count_runs(directory: Path = PAPER_DIR, experiments: tuple[Experiment, ...] = EXPERIMENTS) -> int:
    """How many runs `reproduce` makes (for a progress bar)."""
    return sum(len(s.spec.controllers) for e in experiments for s in scenarios(e, directory))


@dataclass
class Reproduction:
    out: Path
    claims: list[C.Verdict]
    experiments: dict[str, Comparison]
    files: dict[str, Path]
    seconds: float


def grouped(logs: dict[str, RunLog]) -> dict[str, list[RunLog]]:
    """Runs by controller, seeds together (``cf-sri``, ``cf-sri.s2`` … → ``cf-sri``), the spec's seed first."""
    def order(name: str) -> tuple[str, int]:
        base, _, seed = name.partition(".s")
        return base, int(seed) if seed.isdigit() else 0

    out: dict[str, list[RunLog]] = {}
    for name in sorted(logs, key=order):  # (a bundle read back lists its runs in its own order)
        out.setdefault(order(name)[0], []).append(logs[name])
    return out


def _tasks(s: Scenario, priority: int) -> list[str]:
    return [t.name for t in s.tasks if t.priority == priority and math.isfinite(t.tolerance)]


def evaluate(runs: dict[str, dict[str, list[RunLog]]], tasks: dict[str, tuple[list[str], list[str]]],
             noise: dict[str, float | None], reach: dict[str, bool]) -> list[C.Verdict]:
    """Every claim row from the runs (experiment → controller → seeds) and each experiment's main/secondary tasks."""
    def R(k: str) -> dict[str, list[RunLog]]:
        return runs.get(k, {})

    def M(k: str) -> list[str]:
        return tasks.get(k, ([], []))[0]

    def spec(k: str) -> str:
        return next((e.spec for e in EXPERIMENTS if e.key == k), k)

    f2, f3, f4, f5 = spec("fig2"), spec("fig3"), spec("fig4"), spec("fig5_6")
    main3, sec3 = tasks.get("fig3", ([], []))
    v = [
        C.faster("2a", "Fig. 2", "the SRI converges faster than the DLS (paper's λ_DLS = β = 1e-4)", f2, R("fig2"),
                 "cf-sri", "cf-dls", M("fig2")),
        C.less_noticeable("2b", "Fig. 2", "this difference is less noticeable when we reach the steady state", f2,
                          R("fig2"), "cf-sri", "cf-dls", M("fig2")),
        C.both_converge("2c", "Fig. 2", "the effector will converge to the desired pose in both cases", f2, R("fig2"),
                        ["cf-dls", "cf-sri"], M("fig2")),
        C.faster("2d", "ours", "where DLS damps more (λ_DLS = 1e-2), SRI converges faster (the claim where it can hold)",
                 f2, R("fig2"), "cf-sri", "cf-dls-l1e-2", M("fig2")),
        C.pinv_unbounded("S", spec("fig2s"), R("fig2s"), "cf-pinv", ("cf-tsvd", "cf-dls", "cf-sri")),
        _main_vs_secondary(f3, R("fig3"), main3, sec3),
        C.worst("3b", f3, R("fig3"), "cf-tsvd", ("cf-dls", "cf-sri"), main3),
        C.tsvd_discontinuous("3c", f3, R("fig3"), "cf-tsvd", "cf-sri", 1e-2),
        C.both_converge("4a", "Fig. 4", "the truncated Moore-Penrose did not converge", f4, R("fig4"), ["cf-tsvd"],
                        M("fig4"), expect=False),
        C.both_converge("4b", "Fig. 4", "both damped results converged (gradient-projection joint-limit avoidance)",
                        f4, R("fig4"), ["cf-dls", "cf-sri"], M("fig4")),
        C.lower("4c", "Fig. 4", "the SRI kept the trajectory further from singularities", f4, R("fig4"), "cf-dls",
                "cf-sri", C.sigma_median, "median σ_min along the run"),
        C.lower("4d", "Fig. 4", "the SRI had smaller steady-state errors", f4, R("fig4"), "cf-sri", "cf-dls",
                lambda g: C.steady(g, M("fig4")), "steady Σ‖e‖/tol"),
        C.no_singularity("4e", f4, R("fig4"), ["cf-tsvd", "cf-dls", "cf-sri"]),
        C.both_converge("4f", "ours", "QP-SRI (strict, gradient projection) converges on the physical setup", f4,
                        R("fig4"), ["qp-sri"], M("fig4")),
        C.both_converge("4g", "ours", "the paper's law (8) as written (joint_limits, fixed DLS (N_s P)⁺) converges",
                        f4, R("fig4"), [f"cf-sri{LAW8}"], M("fig4")),
        C.limits_reached("6a", f5, R("fig5_6"), f"cf-sri{NOJLA}"),
        C.lower("5a", "Fig. 5", "with the null-space task there is a reduction in the steady-state error", f5,
                R("fig5_6"), "cf-sri", f"cf-sri{NOJLA}", lambda g: C.steady(g, M("fig5_6")), "steady Σ‖e‖/tol"),
        C.undisturbed("5b", f5, R("fig5_6"), "cf-sri", f"cf-sri{NOJLA}", M("fig5_6")),
        C.lower("6b", "Fig. 6", "the joints previously limited are better positioned (further from their limits)", f5,
                R("fig5_6"), f"cf-sri{NOJLA}", "cf-sri", C.limit_margin, "closest approach to a limit", "rad"),
        C.both_converge("5c", "ours", "the paper's law (8) as written converges on Fig. 5–6's target", f5, R("fig5_6"),
                        [f"cf-sri{LAW8}"], M("fig5_6")),
        C.qp_matches("Q1", f2, R("fig2"), "cf-sri", "qp-sri"),
        C.qp_within_limits("Q2", "fig4, fig5_6", {**{f"fig4/{k}": x for k, x in R("fig4").items()},
                                                   **{f"fig5_6/{k}": x for k, x in R("fig5_6").items()}},
                           [f"{e}/{n}" for e in ("fig4", "fig5_6") for n in R(e) if n.startswith("qp-")],
                           noise.get("fig4")),
    ]
    return [_unreachable(x, reach) for x in v]


def _main_vs_secondary(spec: str, runs: dict[str, list[RunLog]], main: list[str], sec: list[str]) -> C.Verdict:
    """Fig. 3a: time to 10 % of the initial error, secondary − main, for the SRI run."""
    claim = "the convergence of the main task is faster than that of the secondary task"
    logs = runs.get("cf-sri", [])
    if not logs:
        return C.Verdict("3a", "Fig. 3", claim, "not evaluated", "", None, "", None, spec, "missing run cf-sri", {})
    g = logs[0]
    tm, ts = C.time_to(g, main, 0.1), C.time_to(g, sec, 0.1)
    d = ts - tm if math.isfinite(tm) else -math.inf
    ev = f"time to 10 % of the initial error under cf-sri: main {C._g(tm, 's')}, secondary {C._g(ts, 's')}"
    return C.Verdict("3a", "Fig. 3", claim, C.decide(d, 2 * g.meta.dt), "t_10%(secondary) − t_10%(main) [s]", d,
                     "> margin: holds", 2 * g.meta.dt, spec, ev, dict(t_main=tm, t_secondary=ts))


def _unreachable(v: C.Verdict, reach: dict[str, bool]) -> C.Verdict:
    """A verdict on a spec whose target the bounded IK cannot reach is inconclusive (the claim is not tested)."""
    if reach.get(v.spec, True) or v.outcome == "not evaluated":
        return v
    return v._replace(outcome="inconclusive", evidence=v.evidence + "; the target is out of reach within the limits")


_STYLE = {"holds": "ok", "does not hold": "bad", "inconclusive": "partial", "not evaluated": "partial"}


def claims_blocks(verdicts: list[C.Verdict]) -> list:
    rows = [[v.key, v.figure, v.claim, v.outcome.upper() if v.outcome != "holds" else "holds", v.metric,
             C._g(v.value), v.threshold, C._g(v.margin), f"`{v.spec}`", v.evidence] for v in verdicts]
    note = ("One row per claim sentence of the paper (§IV), and ours. Margin: 2σ of the paired difference over the "
            f"noise seeds, but at least {C.REL_MARGIN:.0%} of the values compared (and two ticks for times); a "
            "difference within it is inconclusive. Errors are Σ_k ‖e_k‖/tol_k over the main tasks; steady "
            "state = median over the last 10 % of the run; times to 10 % and 1 % are the first tick after which "
            "the error stays below that share of its initial value. Rerun a row with "
            "`cdtsqp compare tasks/paper/<spec>`.")
    return [Table(["#", "figure", "claim", "outcome", "metric", "value", "threshold", "margin", "spec", "measured"],
                  rows, "The paper's claims, one row per sentence, and ours.", [_STYLE[v.outcome] for v in verdicts]),
            Para(note, "note")]


def reproduce(out: Path | None = None, force: bool = False, progress: Progress | None = None,
              directory: Path = PAPER_DIR, experiments: tuple[Experiment, ...] = EXPERIMENTS,
              workers: int = 2) -> Reproduction:
    """Run every experiment, write per-experiment comparisons and the claims report to ``out``.

    ``workers``: processes for the runs and target checks (cdtsqp.analysis.pool; 1 = this process).
    An experiment's report is written as soon as its runs are in, while the workers run the rest."""
    t0 = time.perf_counter()
    plan = [(e, scenarios(e, directory)) for e in experiments]  # every spec checked before running
    target = prepare_output(out, f"reproduce-{stamp()}", force)
    jobs, owner = [], []
    for i in sorted(range(len(plan)), key=lambda i: -sum(s.ticks * len(s.spec.controllers) for s in plan[i][1])):
        scs = plan[i][1]  # the longest experiments first: the short ones fill the gaps at the end
        jobs += [Job("run", s, n, umin=".s" not in n) for s in scs for n in s.spec.controllers]  # (seeds: not drawn)
        jobs.append(Job("reach", scs[0]))
        owner += [i] * (sum(len(s.spec.controllers) for s in scs) + 1)
    left = {i: owner.count(i) for i in range(len(plan))}
    got: dict[int, list[Done]] = {i: [] for i in range(len(plan))}
    runs: dict[str, dict[str, list[RunLog]]] = {}
    tasks, noise, reach, checks, flags, comps = {}, {}, {}, {}, {}, {}

    def started(j: int):
        job = jobs[j]
        if progress is None or job.kind != "run":
            return None
        return progress(f"{plan[owner[j]][0].key} · {job.controller}", job.scenario.ticks)

    def _finish(d: Done) -> None:
        """File one result; once all of an experiment's jobs are in, write that experiment's files."""
        i = owner[d.index]
        got[i].append(d)
        left[i] -= 1
        if left[i]:
            return
        exp, scs = plan[i]
        done = sorted(got[i], key=lambda x: x.index)
        names = [jobs[x.index].controller for x in done if x.log is not None]
        results = [x for x in done if x.log is not None]
        logs = {n: r.log for n, r in zip(names, results)}
        runs[exp.key] = grouped(logs)
        s0 = scs[0]
        tasks[exp.key] = (_tasks(s0, 1), _tasks(s0, 2))
        sim = s0.spec.simulator
        noise[exp.key] = (float(sim.noise.std) if sim.noise is not None else 0.0) if sim.type == "mujoco" else None
        got_reach, rec = next(x.reach for x in done if x.reach is not None), s0.spec.reach
        reach[exp.spec] = got_reach.reachable
        checks[exp.key] = [f"`{exp.spec}`", "—" if rec is None else f"{rec.residual:.3g} / {rec.sigma_min:.3g} / "
                           f"{rec.limit_margin:.3g}", f"{got_reach.residual:.3g} / {got_reach.sigma_min:.3g} / "
                           f"{got_reach.limit_margin:.3g}", "yes" if got_reach.reachable else "NO"]
        flags[exp.key] = [[exp.key, n, a] for n, log in logs.items() for a in summarize(log).anomalies]
        intro = scenario_intro(s0, list(s0.spec.controllers))
        if len(scs) > 1:
            intro.append(Para(f"Also run: {', '.join(n for s in scs[1:] for n in s.spec.controllers)} "
                              f"(`{NOJLA}`: without `{exp.without}`; `{LAW8}`: the paper's law (8) with a joint_limits "
                              "task; `.sN`: noise seed N)."))
        sub = target / exp.key
        sub.mkdir(exist_ok=True)
        mu = next((c.mu for c in s0.spec.controllers.values() if getattr(c, "inversion", "") == "sri"), None)
        lev = leverage_figure(s0, logs, sub) if exp.without or exp.law8 else None
        plotted = [g for n, g in logs.items() if ".s" not in n]  # seeds: in the tables, not the plots
        umin = {jobs[x.index].controller: x.umin for x in results if x.umin is not None}
        paper = experiment_figure(exp.key, exp.title, plotted, tasks[exp.key], mu, umin, sub)
        comps[exp.key] = write_comparison(
            sub, [r.log for r in results], title=exp.title, intro=intro, units=scenario_units(s0), mu=mu,
            model_path=s0.robot.model_path, stopped=[r.stopped for r in results],
            info={"experiment": exp.key, "spec_path": str(s0.path), "simulator": sim.type},
            plotted=plotted, which=plots_for(exp.joints), figures=[paper], bundle=write_rrd)
        if lev is not None:
            comps[exp.key].blocks.insert(_body_len(comps[exp.key]), Figure(lev, LEVERAGE_CAPTION))

    with bundle_writer(workers > 1) as write_rrd:
        for d in run_jobs(jobs, workers, started):
            _finish(d)
    order = [e.key for e, _ in plan]
    checks = [checks[k] for k in order]
    flags = [row for k in order for row in flags[k]]
    verdicts = evaluate(runs, tasks, noise, reach)
    seconds = time.perf_counter() - t0
    seeds = sorted({int(getattr(s.spec.simulator, "seed", 0)) for _, scs in plan for s in scs
                    if s.spec.simulator.type == "mujoco"})
    prov = provenance(seconds=seconds, seeds=seeds, runs=sum(len(x) for g in runs.values() for x in g.values()))
    blocks = [Heading("Reproducing the paper's experiments: claims and verdicts", 1)]
    blocks += claims_blocks(verdicts)
    blocks.append(Table(["experiment", "controller", "flag"], flags or [["—", "—", "none"]],
                        "Anomaly flags of every run (chattering, velocity bursts, runs ending while the error still "
                        "decays); a verdict resting on a flagged run deserves a second look."))
    blocks.append(Table(["spec", "recorded residual / σ_min / limit margin", "recomputed", "reachable"], checks,
                        "Targets checked by a bounded IK within the joint limits (cdtsqp.scenario.reach): residual "
                        "max_k ‖e_k‖/tol_k [1], σ_min of the main task there, distance to a limit [rad]."))
    blocks.append(Table(["item", "value"], [[k, str(v)] for k, v in prov.items()], "Provenance."))
    for exp, _ in plan:
        comp = comps[exp.key]
        blocks += [Heading(exp.title, 2), Para(f"Details: `{exp.key}/report.html`, `{exp.key}/runs.rrd`.")]
        blocks += [Heading(b.text, 3) if isinstance(b, Heading) else b for b in comp.blocks[: _body_len(comp)]]
    md, page = write_report(blocks, target, "cdtsqp reproduce: claims and verdicts")
    claims_json = target / "claims.json"
    claims_json.write_text(json.dumps(_plain({"seconds": seconds, "cdtsqp_version": __version__, "provenance": prov,
                                              "claims": [v._asdict() for v in verdicts]}), indent=2, allow_nan=False),
                           encoding="utf-8")
    return Reproduction(target, verdicts, comps, {"report.md": md, "report.html": page, "claims.json": claims_json},
                        seconds)


def select(only: list[str] | None) -> tuple[Experiment, ...]:
    """The experiments named in ``only`` (keys of EXPERIMENTS, e.g. ``fig2``), in their order; all if None."""
    if not only:
        return EXPERIMENTS
    keys = [e.key for e in EXPERIMENTS]
    for k in only:
        if k not in keys:
            raise InputError("--only", "", f"an experiment of reproduce: {', '.join(keys)}", repr(k))
    return tuple(e for e in EXPERIMENTS if e.key in only)


def _body_len(comp: Comparison) -> int:
    """The report body up to (not including) its Definitions section."""
    for i, b in enumerate(comp.blocks):
        if isinstance(b, Heading) and b.text == "Definitions":
            return i
    return len(comp.blocks)


def _plain(x):
    """JSON-able: non-finite floats become None, numpy scalars plain numbers."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):
        x = x.item()
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    return x
