"""`cdtsqp validate`, `schema`, `run` and `tick`: specs in, runs and their summaries out."""

from __future__ import annotations

import json as _json
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer
from cdtsqp.cli.common import Controllers, Spec, Wide, controller_names, print_json, spec_path, user_errors, wide_console
from rich.console import Console
from rich.markup import escape
from rich.table import Table

if TYPE_CHECKING:  # the library is imported inside the commands (start-up time)
    from cdtsqp.run.runner import RunResult
    from cdtsqp.scenario.scenario import Scenario


def validate(spec: Spec, sim: Annotated[Optional[str], typer.Option(
        "--sim", help="check for this simulator instead of the spec's: kinematic | mujoco")] = None) -> None:
    """Check a spec (schema, robot, joint names, targets) and the simulator `run` would build, without running it."""
    from cdtsqp.run.preflight import preflight
    from cdtsqp.scenario.scenario import load_scenario

    with user_errors():
        s = _with_simulator(load_scenario(spec_path(spec)), sim)
        warnings = preflight(s)
    cons = f", {len(s.constraints)} constraints (QP only)" if s.constraints else ""
    typer.echo(f"{spec}: valid — robot {s.robot.name} ({s.robot.n} joints), {len(s.tasks)} tasks{cons}, "
               f"{s.ticks} ticks of {s.dt} s, controllers: {', '.join(s.spec.controllers)}, "
               f"simulator {s.spec.simulator.type}")
    for w in warnings:
        Console(stderr=True, highlight=False).print(f"warning: {w}", soft_wrap=True, markup=False)


def schema(descriptor: Annotated[bool, typer.Option(
        "--descriptor", help="the robot descriptor's schema instead of the task spec's")] = False) -> None:
    """Print the JSON Schema of task specs, or of robot descriptors (for editor completion)."""
    if descriptor:
        from cdtsqp.robot.descriptor import schema as descriptor_schema

        typer.echo(_json.dumps(descriptor_schema(), indent=2))
        return
    from cdtsqp.scenario.spec import schema as spec_schema

    typer.echo(_json.dumps(spec_schema(), indent=2))


def _with_simulator(s: Scenario, sim: str | None) -> Scenario:
    if sim is None or sim == s.spec.simulator.type:
        return s
    from cdtsqp.sim import parse_sim_config

    s.spec.simulator = parse_sim_config({"type": sim}, "--sim")
    return s


def _chosen(s: Scenario, controllers: list[str] | None) -> list[str]:
    from cdtsqp.errors import InputError

    names = controllers or list(s.spec.controllers)
    for n in names:
        if n not in s.spec.controllers:
            raise InputError("--controller", "", f"a controller of {s.path}: {', '.join(s.spec.controllers)}", repr(n))
    return names


def _recording_path(s: Scenario, controller: str, rrd: Path | None, several: bool, stamp: str,
                    out: Path | None = None) -> Path:
    if rrd is not None:
        return rrd.with_name(f"{rrd.stem}-{controller}{rrd.suffix or '.rrd'}") if several else rrd
    return (out or Path(s.spec.output)) / f"{s.name}-{controller}-{stamp}.rrd"


def _output_paths(s: Scenario, names: list[str], rrd: Path | None, out: Path | None, stamp: str,
                  force: bool) -> dict[str, Path]:
    """Every recording this run will write, checked before any tick is computed (docs/design.md §7):
    safe names, the folder writable, no file replaced without --force."""
    from cdtsqp.recording.paths import check_files, check_folder, inside, safe_name

    safe_name(s.name, str(s.path), "name")
    for n in names:
        safe_name(n, str(s.path), "controllers")
    paths = {n: _recording_path(s, n, rrd, len(names) > 1, stamp, out) for n in names}
    if rrd is not None:
        option, field, folder = "--rrd", "", rrd.parent
    else:
        option, field, folder = ("--out", "", out) if out is not None else (str(s.path), "output", Path(s.spec.output))
        check_folder(folder, option, field)
    for p in paths.values():
        inside(p, folder, option)
    check_files(list(paths.values()), option, force)
    return paths


def _check_via(via: str) -> str:
    """An endpoint the client can connect to: tcp://HOST:PORT, ipc://PATH or udp://HOST:PORT."""
    import re

    from cdtsqp.errors import InputError

    m = re.fullmatch(r"(?:tcp|udp)://([^\s:/]+|\[[0-9A-Fa-f:.]+\]):(\d{1,5})|ipc://\S+", via)
    if not m or (m.group(2) and not 0 < int(m.group(2)) < 65536):
        raise InputError("--via", "", "a `cdtsqp serve` endpoint: tcp://HOST:PORT (or ipc://PATH, "
                                      "udp://127.0.0.1:PORT)", repr(via))
    return via


def _render(s: Scenario, res: RunResult, path: Path | None, name: str, stamp: str, console: Console,
            out: Path | None = None) -> str | None:
    """PNG frames of a MuJoCo run whose spec asks for them; a missing GL library is a warning."""
    render = getattr(s.spec.simulator, "render", None)
    if render is None:
        return None
    from cdtsqp.sim.render import RenderError

    out = (path.with_suffix("") if path else (out or Path(s.spec.output)) / f"{s.name}-{name}-{stamp}").with_name(
        (path.stem if path else f"{s.name}-{name}-{stamp}") + "-frames")
    try:
        result = res.simulator.render_frames(out)
    except RenderError as exc:
        return f"[yellow]frames not rendered:[/yellow] {exc}"
    return f"{len(result.paths)} frames ({result.backend}) in {out}"


def run(
    spec: Spec,
    controller: Controllers = None,
    sim: Annotated[Optional[str], typer.Option("--sim", help="override the spec's simulator: kinematic | mujoco")] = None,
    json: Annotated[bool, typer.Option("--json", help="print the summaries as one JSON document")] = False,
    rrd: Annotated[Optional[Path], typer.Option("--rrd", help="recording path (suffixed per controller when several)")] = None,
    out: Annotated[Optional[Path], typer.Option("--out", help="recordings folder (default: the spec's output)",
                                                metavar="DIR")] = None,
    no_log: Annotated[bool, typer.Option("--no-log", help="write no recording")] = False,
    spawn: Annotated[bool, typer.Option("--spawn", help="open the Rerun viewer on the recording")] = False,
    via: Annotated[Optional[str], typer.Option("--via", help="compute the commands in a `cdtsqp serve` at this "
                                               "endpoint (tcp://..., udp://...); the simulator is the robot")] = None,
    force: Annotated[bool, typer.Option("--force", help="replace recordings that already exist")] = False,
    wide: Wide = False,
) -> None:
    """Run a spec under its controllers; print a summary table and write a Rerun recording per run."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from cdtsqp.errors import InputError
    from cdtsqp.recording.recorder import spawn_viewer, write_recording
    from cdtsqp.run.runner import RunInterrupted
    from cdtsqp.run.runner import run as run_scenario
    from cdtsqp.run.summary import summary_table
    from cdtsqp.run.tracking import tracking_lines
    from cdtsqp.scenario.scenario import load_scenario

    with user_errors(), _interrupts() as interrupted:
        controller = controller_names(controller)
        console = wide_console(len(controller or []) or 6, stderr=json, wide=wide)
        if rrd is not None and out is not None:
            raise InputError("--rrd/--out", "", "one of --rrd (a file) or --out (a folder), not both")
        if via is not None:
            _check_via(via)
        s = _with_simulator(load_scenario(spec_path(spec)), sim)
        names = _chosen(s, controller)
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        paths = {} if no_log else _output_paths(s, names, rrd, out, stamp, force)
        results: list[tuple[str, RunResult, Path | None]] = []
        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                      TimeRemainingColumn(), console=console, transient=True) as progress:
            for name in names:
                bar = progress.add_task(f"{s.name} · {name}", total=s.ticks)
                on_tick = (lambda k, b=bar: progress.update(b, completed=k + 1) if k % 50 == 49 else None)
                path = paths.get(name)
                try:
                    res = _via(s, name, via, on_tick) if via else run_scenario(s, name, on_tick=on_tick)
                except RunInterrupted as exc:  # keep what was computed: a recording marked incomplete
                    interrupted.update(result=exc.result, path=path, name=name, signal=exc.signal_name)
                    if path is not None:
                        with _signals_ignored():
                            write_recording(exc.result.log, path, model_path=s.robot.model_path)
                    raise
                if path is not None:
                    with _signals_ignored():  # a completed run is kept whatever the timing of a Ctrl-C
                        write_recording(res.log, path, model_path=s.robot.model_path)
                    interrupted.setdefault("written", []).append(path)
                results.append((name, res, path))
                frames = _render(s, res, path, name, stamp, console, out)
                if frames:
                    console.print(f"  {name}: {frames}")
    if json:
        print_json({"spec": str(spec), "runs": [
            {"controller": n, "summary": r.summary.to_dict(), "stopped": r.stopped,
             "recording": str(p) if p else None} for n, r, p in results]})
    else:
        console.print(summary_table([r.summary for _, r, _ in results], [n for n, _, _ in results]))
        for n, r, p in results:
            console.print(f"[bold]{n}[/bold]: {escape(r.summary.verdict)}"
                          + (f" — stopped early: {escape(r.stopped)}" if r.stopped else ""),
                          soft_wrap=True)  # prose: the terminal wraps it, a pipe keeps one line per run
            for w in r.summary.warnings_text:  # limits broken though the run completed
                console.print(f"  [yellow]warning:[/yellow] {escape(w)}", soft_wrap=True)
            for line in tracking_lines(r.summary.tracking):  # moving targets (docs/design.md §4.1)
                console.print(f"  {escape(line)}", soft_wrap=True)
            if p:
                console.print(f"  recording: {p}", soft_wrap=True)
    if spawn:
        for _, _, p in results:
            if p:
                Console(stderr=True).print(spawn_viewer(p))
    failed = [n for n, r, _ in results if r.failed]
    if failed:
        from cdtsqp.cli.common import err_console

        err_console.print(f"[red]error:[/red] {escape(', '.join(failed))} failed (see above); the other runs "
                          "completed and every recording was written (the failed ones marked incomplete)",
                          markup=True, soft_wrap=True)
        raise typer.Exit(1)


def _via(s: Scenario, name: str, via: str, on_tick):
    """A run through a service; a ZeroMQ failure (an endpoint it cannot use) names --via."""
    import zmq

    from cdtsqp.errors import InputError
    from cdtsqp.service.bridge import run_via

    try:
        return run_via(s, name, via, on_tick=on_tick)
    except zmq.error.ZMQError as exc:
        raise InputError("--via", "", "a reachable `cdtsqp serve` endpoint (tcp://HOST:PORT)",
                         f"{via!r} ({exc})") from None


@contextmanager
def _signals_ignored() -> Iterator[None]:
    """SIGINT and SIGTERM ignored while a partial recording is written (a second Ctrl-C keeps it)."""
    import signal

    old = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


@contextmanager
def _interrupts() -> Iterator[dict]:
    """SIGTERM ends a run as Ctrl-C does; either exits 130 (SIGINT) / 143 (SIGTERM) with one
    paragraph saying what was kept (docs/design.md §7), never a traceback."""
    import signal

    from cdtsqp.run.runner import Terminated

    def on_term(signum, frame):
        raise Terminated("SIGTERM")

    state: dict = {}
    try:
        old = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread (e.g. a test runner's worker): SIGTERM keeps its handler
        old = None
    try:
        yield state
    except KeyboardInterrupt as exc:
        from cdtsqp.cli.common import err_console

        sig = state.get("signal") or getattr(exc, "signal_name", "SIGINT")
        written = state.get("written", [])
        kept = (f"; the recordings of the runs before it are kept ({', '.join(map(str, written))})" if written
                else "")
        if "result" in state:
            what = (f"{state['name']} stopped at {state['result'].log.ticks} ticks; "
                    + (f"its partial recording (marked incomplete) is {state['path']}"
                       if state.get("path") else "no recording (--no-log)") + kept)
        else:
            what = "no run was being computed" + (kept or "; no recording written")
        err_console.print(f"[red]interrupted by {sig}:[/red] {escape(what)}", markup=True, soft_wrap=True)
        raise typer.Exit(143 if sig == "SIGTERM" else 130) from None
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


def tick(
    spec: Spec,
    q: Annotated[Optional[str], typer.Option("--q", help="Θ as 'v1,...,vn' [rad] (default: the spec's initial)")] = None,
    controller: Annotated[Optional[list[str]], typer.Option(
        "--controller", "-c", help="controller name (default: the first; repeat, or a,b, for several)")] = None,
    json: Annotated[bool, typer.Option("--json", help="print JSON (a list with several -c)")] = False,
) -> None:
    """One control step: task errors, singular values of the task matrices, damping, q̇."""
    from cdtsqp.cli.robots_cmd import parse_q
    from cdtsqp.scenario.scenario import load_scenario

    with user_errors():
        s = load_scenario(spec_path(spec))
        chosen = controller_names(controller)
        names = _chosen(s, chosen) if chosen else _chosen(s, None)[:1]
        theta = parse_q(q, s.robot, "--q") if q is not None else s.theta0
        docs = [_tick(s, spec, name, theta) for name in names]
    if json:
        print_json(docs if len(docs) > 1 else docs[0])
        return
    for doc in docs:
        _print_tick(s, doc)


def _tick(s: Scenario, spec: str, name: str, theta) -> dict:
    """One ControlStep of controller ``name`` at Θ, with the per-task and per-level terms."""
    import numpy as np

    res = s.control_step(name)(theta)
    cmd = res.command
    terms = {t.name: t.terms(res.cdts, theta) for t in s.tasks}
    levels = []
    for k, prio in enumerate(sorted({t.priority for t in s.tasks}), start=1):
        level = [terms[t.name] for t in s.tasks if t.priority == prio]
        N = np.vstack([t.N for t in level])
        levels.append({"priority": k, "tasks": [t.name for t in level],
                       "singular_values": np.linalg.svd(N, compute_uv=False),
                       "intrinsic_rank": min(sum(t.dof for t in level), s.robot.n)})
    doc = {"spec": str(spec), "controller": name, "q": theta,
           "tasks": [{"name": t.name, "error": terms[t.name].e, "error_norm": float(np.linalg.norm(terms[t.name].e)),
                      "singular_values": np.linalg.svd(terms[t.name].N, compute_uv=False)} for t in s.tasks],
           "levels": levels, "chi": res.chi, "sigma_min": cmd.sigma_min, "damping": cmd.damping,
           "status": cmd.status, "fallback": cmd.fallback, "qdot": cmd.qdot,
           "joint_names": list(s.robot.joint_names)}
    return doc


def _print_tick(s: Scenario, doc: dict) -> None:
    import numpy as np

    console = Console()
    t = Table(title=f"{s.name} · {doc['controller']}: one tick")
    for col in ("task", "‖e‖", "singular values of N"):
        t.add_column(col, overflow="fold")
    for d in doc["tasks"]:
        t.add_row(d["name"], f"{d['error_norm']:.3e}", np.array2string(d["singular_values"], precision=4))
    console.print(t)
    console.print(f"σ_min {doc['sigma_min']:.3e} · damping {doc['damping']:.3e} · χ {doc['chi']:.3f} · "
                  f"status {doc['status']}" + (" (fallback)" if doc["fallback"] else ""))
    q_table = Table(title="q̇ [rad/s]")
    for j in s.robot.joint_names:
        q_table.add_column(j, overflow="fold")
    q_table.add_row(*[f"{v:+.4f}" for v in doc["qdot"]])
    console.print(q_table)
