"""`cdtsqp reproduce`: the paper's experiments (tasks/paper/), plus our QP controllers, and verdicts.

Each experiment is one spec with the paper's parameters (§IV); the QP twin of every closed-form
DLS / SRI controller is added (same damping, strict priorities when the spec has secondary
tasks), and Fig. 5–6 also runs without its joint-limit task. Every experiment gets a full
comparison directory (:mod:`cdtsqp.analysis.compare`); the top-level report opens with the table of
claims and verdicts (:mod:`cdtsqp.analysis.claims`), each computed from the runs' logs.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

from cdtsqp.version import __version__
from cdtsqp.analysis import claims as C
from cdtsqp.analysis.compare import (
    Comparison,
    Progress,
    prepare_output,
    run_controllers,
    scenario_intro,
    stamp,
    write_comparison,
)
from cdtsqp.analysis.metrics import scenario_units
from cdtsqp.analysis.report import Figure, Heading, Para, Table, write_report
from cdtsqp.control.config import ClosedFormConfig, parse_config
from cdtsqp.data import TASKS_DIR
from cdtsqp.errors import SpecError
from cdtsqp.run.runlog import RunLog
from cdtsqp.scenario.scenario import Scenario, build_scenario, check_initial_limits
from cdtsqp.scenario.spec import Spec, load_spec

PAPER_DIR = TASKS_DIR / "paper"
NOJLA = "-nojla"


@dataclass(frozen=True)
class Experiment:
    key: str  # directory name in the output
    spec: str  # file in tasks/paper/
    title: str
    without: str | None = None  # a task also run removed (controllers suffixed -nojla)


EXPERIMENTS = (
    Experiment("fig2", "fig2_dls_vs_sri.yaml", "Fig. 2: DLS vs SRI, error norm"),
    Experiment("fig3", "fig3_priority.yaml", "Fig. 3: pinv / tsvd vs DLS vs SRI under the priority law (9–10)"),
    Experiment("fig4", "fig4_physical.yaml", "Fig. 4: the physical setup (MuJoCo, noise, push): error norm and σ_min"),
    Experiment("fig5_6", "fig5_6_joint_limits.yaml", "Fig. 5–6: with and without null-space joint-limit avoidance",
               without="joint_limits"),
)


def with_qp_twins(spec: Spec) -> Spec:
    """The spec plus ``qp-<inversion>`` for every closed-form DLS / SRI controller it has."""
    spec = spec.model_copy(deep=True)
    strict = any(t.priority == 2 for t in spec.tasks)
    for name, cfg in list(spec.controllers.items()):
        if not isinstance(cfg, ClosedFormConfig) or cfg.inversion not in ("dls", "sri"):
            continue
        twin = f"qp-{cfg.inversion}"
        if twin not in spec.controllers:
            spec.controllers[twin] = parse_config({
                "type": "qp", "damping": cfg.inversion, "lambda": cfg.lambda_, "lambda_max": cfg.lambda_max,
                "mu": cfg.mu, "beta": cfg.beta, "priority": "strict" if strict else "soft"})
    return spec


def without_task(spec: Spec, task: str, path: Path) -> Spec:
    """The spec with one task removed and every controller renamed ``<name>-nojla``."""
    if task not in [t.name for t in spec.tasks]:
        raise SpecError(path, "tasks", f"a task named {task!r} (the experiment removes it in a second run)")
    spec = spec.model_copy(deep=True)
    spec.tasks = [t for t in spec.tasks if t.name != task]
    spec.controllers = {f"{n}{NOJLA}": c for n, c in spec.controllers.items()}
    return spec


def scenarios(exp: Experiment, directory: Path = PAPER_DIR) -> list[Scenario]:
    """The experiment's scenario(s), QP twins included."""
    path = directory / exp.spec
    spec = with_qp_twins(load_spec(path))
    out = [build_scenario(spec, path)]
    check_initial_limits(out[0])  # as load_scenario does for every spec file
    if exp.without:
        out.append(build_scenario(without_task(spec, exp.without, path), path))
    return out


def count_runs(directory: Path = PAPER_DIR) -> int:
    """How many runs `reproduce` makes (for a progress bar)."""
    return sum(len(s.spec.controllers) for e in EXPERIMENTS for s in scenarios(e, directory))


@dataclass
class Reproduction:
    out: Path
    claims: list[C.Verdict]
    experiments: dict[str, Comparison]
    files: dict[str, Path]
    seconds: float


def _noise(s: Scenario) -> float | None:
    sim = s.spec.simulator
    if sim.type != "mujoco":
        return None
    return float(sim.noise.std) if sim.noise is not None else 0.0


def evaluate(logs: dict[str, dict[str, RunLog]], noise: dict[str, float | None]) -> list[C.Verdict]:
    """Every claim's verdict from the runs (experiment key → controller → log)."""
    get = lambda k: logs.get(k, {})  # noqa: E731
    pairs = [(k, get(k)[cf], get(k)[qp]) for k, cf, qp in
             (("fig2", "cf-sri", "qp-sri"), ("fig5_6", f"cf-sri{NOJLA}", f"qp-sri{NOJLA}"))
             if cf in get(k) and qp in get(k)]
    return [
        C.sri_faster_than_dls(get("fig2")),
        C.tsvd_worst(get("fig3")),
        C.sri_physical(get("fig4")),
        C.jla_helps(get("fig5_6"), "cf-sri", f"cf-sri{NOJLA}"),
        C.qp_matches_sri(pairs),
        C.qp_within_limits(logs, noise),
    ]


_STYLE = {"holds": "ok", "partly holds": "partial", "does not hold": "bad", "not evaluated": "partial"}


def claims_blocks(verdicts: list[C.Verdict]) -> list:
    rows = [[v.key, v.claim, v.verdict.upper() if v.verdict != "holds" else "holds", v.evidence, v.reason or "—"]
            for v in verdicts]
    thresholds = (
        f"Thresholds: steady states are similar if both are within tolerance or within ×{C.SIMILAR_RATIO:g}; "
        f"a command jump is a discontinuity if ≥ {C.JUMP_FACTOR:g}× the SRI's largest per-tick jump; "
        f"σ_min < {C.SINGULAR_SIGMA:g} (= β) counts as singular; a null-space task 'does not disturb' the main "
        f"task if its error changes by ≤ {C.UNDISTURBED:.0%} of the initial error; QP and closed form match "
        f"if |Δq̇| ≤ {C.MATCH_QDOT:g} rad/s; 'at least as well' = steady error ≤ ×{C.AS_WELL:g}. Errors are "
        "Σ_k ‖e_k‖/tol_k over the main tasks; steady state = median over the last 10 % of the run.")
    return [Table(["#", "claim", "verdict", "measured in our runs", "likely reason (when it does not hold)"], rows,
                  "The paper's claims (1–4) and ours (5–6), with the numbers they rest on.",
                  [_STYLE[v.verdict] for v in verdicts]),
            Para(thresholds, "note")]


def reproduce(out: Path | None = None, force: bool = False, progress: Progress | None = None,
              directory: Path = PAPER_DIR, experiments: tuple[Experiment, ...] = EXPERIMENTS) -> Reproduction:
    """Run every experiment, write per-experiment comparisons and the claims report to ``out``."""
    t0 = time.perf_counter()
    plan = [(e, scenarios(e, directory)) for e in experiments]  # every spec checked before running
    target = prepare_output(out, f"reproduce-{stamp()}", force)
    logs: dict[str, dict[str, RunLog]] = {}
    noise: dict[str, float | None] = {}
    comps: dict[str, Comparison] = {}
    for exp, scs in plan:
        results, names = [], []
        for s in scs:
            names += list(s.spec.controllers)
            results += run_controllers(s, list(s.spec.controllers), progress, label=exp.key)
        logs[exp.key] = {n: r.log for n, r in zip(names, results)}
        noise[exp.key] = _noise(scs[0])
        s0 = scs[0]
        intro = scenario_intro(s0, list(s0.spec.controllers))
        if exp.without:
            intro.append(Para(f"Also run without the task `{exp.without}`: controllers suffixed `{NOJLA}`."))
        sub = target / exp.key
        sub.mkdir(exist_ok=True)
        mu = next((c.mu for c in s0.spec.controllers.values() if getattr(c, "inversion", "") == "sri"), None)
        comps[exp.key] = write_comparison(
            sub, [r.log for r in results], title=exp.title, intro=intro, units=scenario_units(s0), mu=mu,
            model_path=s0.robot.model_path, stopped=[r.stopped for r in results],
            info={"experiment": exp.key, "spec_path": str(s0.path), "simulator": s0.spec.simulator.type})
    verdicts = evaluate(logs, noise)
    seconds = time.perf_counter() - t0
    blocks = [Heading("Reproducing the paper's experiments: claims and verdicts", 1)]
    blocks += claims_blocks(verdicts)
    blocks.append(Para(f"{sum(len(v) for v in logs.values())} runs in {seconds:.0f} s; cdtsqp {__version__}, "
                       f"{stamp()}. Specs: `{directory}`. Each experiment's own report, metrics and Rerun "
                       "file are in its subdirectory.", "note"))
    for exp, _ in plan:
        comp = comps[exp.key]
        blocks += [Heading(exp.title, 2), Para(f"Details: `{exp.key}/report.html`, `{exp.key}/runs.rrd`.")]
        blocks += [Heading(b.text, 3) if isinstance(b, Heading) else b for b in comp.blocks[: _body_len(comp)]
                   if not (isinstance(b, Figure) and b.path.stem in ("tick", "damping"))]
    md, page = write_report(blocks, target, "cdtsqp reproduce: claims and verdicts")
    claims_json = target / "claims.json"
    claims_json.write_text(json.dumps(_plain({"seconds": seconds, "cdtsqp_version": __version__, "claims": [
        {"key": v.key, "claim": v.claim, "verdict": v.verdict, "evidence": v.evidence, "reason": v.reason,
         "numbers": v.numbers} for v in verdicts]}), indent=2, allow_nan=False), encoding="utf-8")
    return Reproduction(target, verdicts, comps, {"report.md": md, "report.html": page, "claims.json": claims_json},
                        seconds)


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
