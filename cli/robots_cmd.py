"""`cdtsqp robots` (list, `add`, `show`) and `cdtsqp kinematics`: the robots, a descriptor written for
a URDF/MJCF (cdtsqp.robot.authoring.add_robot), and the CDTS at given configurations."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer
from cdtsqp.cli.common import Wide, print_json, user_errors
from rich.console import Console
from rich.table import Table

from cdtsqp.errors import InputError

if TYPE_CHECKING:  # the library is imported inside the commands (start-up time)
    import numpy as np

    from cdtsqp.cdts.space import Cdts
    from cdtsqp.robot.model import Robot


robots_app = typer.Typer(invoke_without_command=True, no_args_is_help=False, rich_markup_mode=None,
                         help="List the shipped robots; `add` writes a descriptor for a model, `show` prints one.")


@robots_app.callback()
def robots_main(ctx: typer.Context,
                json: Annotated[bool, typer.Option("--json", help="print JSON")] = False, wide: Wide = False) -> None:
    """List the shipped robots: DOF, arms, end-effector frames, descriptor (`add`, `show`: see their --help)."""
    if ctx.invoked_subcommand is None:
        robots(json=json, wide=wide)


def _joint_list(text: Optional[str], option: str) -> Optional[list[str]]:
    if text is None:
        return None
    names = [j.strip() for j in text.split(",") if j.strip()]
    if not names:
        raise InputError(option, "", "comma-separated joint names, root to tip", repr(text))
    return names


@robots_app.command("add")
def robots_add(
    name: Annotated[str, typer.Argument(help="the robot's name (the descriptor's name field)")],
    model: Annotated[str, typer.Option("--model", help="a URDF/MJCF file, or PACKAGE:ROBOT (example-robot-data:baxter)")],
    ee1: Annotated[str, typer.Option("--ee1", help="arm 1's end-effector frame (URDF link, MJCF site/body)")],
    ee2: Annotated[str, typer.Option("--ee2", help="arm 2's end-effector frame")],
    out: Annotated[Optional[Path], typer.Option("--out", help="descriptor file to write (default ./NAME.yaml)")] = None,
    arm1: Annotated[Optional[str], typer.Option("--arm1", help="arm 1's joints 'j1,j2,...' (default: found)")] = None,
    arm2: Annotated[Optional[str], typer.Option("--arm2", help="arm 2's joints (default: found)")] = None,
    velocity: Annotated[Optional[float], typer.Option(
        "--velocity", help="[rad/s] velocity limit for joints the model has none for (else asked on a terminal)")] = None,
    force: Annotated[bool, typer.Option("--force", help="overwrite an existing --out")] = False,
    samples: Annotated[int, typer.Option("--samples", min=1, help="poses the home rule samples")] = 8192,
    json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """Write a commented descriptor YAML for a model: chains, limits, a home pose (σ_min of each arm)."""
    import sys

    from cdtsqp.robot.authoring import add_robot

    with user_errors():
        ask = None
        if velocity is None and sys.stdin.isatty():
            def ask(joint: str) -> float:
                return typer.prompt(f"velocity limit of {joint} [rad/s] (the model has none)", type=float)
        added = add_robot(name, model, ee1, ee2, out=out, force=force, arm1=_joint_list(arm1, "--arm1"),
                          arm2=_joint_list(arm2, "--arm2"), velocity=velocity, ask=ask, samples=samples)
    p = added.proposal
    doc = {"descriptor": str(added.path), "model": str(p.model_path), "arms": [list(a) for a in p.arms],
           "home": p.home, "sigma_min": list(p.sigma_min), "velocity_given": p.v_given}
    if json:
        print_json(doc)
        return
    Console().print(f"wrote {added.path} ({added.robot.n} joints: arm 1 {len(p.arms[0])}, arm 2 {len(p.arms[1])}); "
                    f"σ_min at home: arm 1 {p.sigma_min[0]:.3g}, arm 2 {p.sigma_min[1]:.3g}"
                    + (f"; velocity limits given for {', '.join(p.v_given)}" if p.v_given else ""), highlight=False)


@robots_app.command("show")
def robots_show(
    robot: Annotated[str, typer.Argument(help="a shipped robot name or a descriptor path")],
    json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """Print a robot's chains (joint kind, limits, home), end-effector frames and model."""
    from cdtsqp.robot.authoring import robot_summary
    from cdtsqp.robot.model import load_robot

    with user_errors():
        doc = robot_summary(load_robot(robot))
    if json:
        print_json(doc)
        return
    console = Console()
    console.print(f"[bold]{doc['name']}[/bold]: {doc['description']}\nmodel {doc['model']}\n"
                  f"descriptor {doc['descriptor']}", highlight=False)
    for arm in doc["arms"]:
        t = Table(title=f"{arm['name']} → {arm['end_effector']}  (σ_min at home {arm['sigma_min_home']:.3g})")
        for col in ("joint", "kind", "lo", "hi", "v_max", "home"):
            t.add_column(col)
        for j in arm["joints"]:
            t.add_row(j["name"], j["kind"], f"{j['lo']:.4g}", f"{j['hi']:.4g}", f"{j['v_max']:.4g}", f"{j['home']:.4g}")
        console.print(t)
    console.print(f"frames ({len(doc['frames'])}): {', '.join(doc['frames'])}", highlight=False)


def robots(json: bool = False, wide: bool = False) -> None:
    """List the shipped robots: DOF, arms, end-effector frames, descriptor."""
    from cdtsqp.robot.model import load_robot, shipped_robots

    with user_errors():
        rows = []
        for name in shipped_robots():
            r = load_robot(name)
            rows.append({"name": r.name, "dof": r.n, "description": r.description,
                         "arms": [{"name": a, "joints": list(j), "end_effector": f}
                                  for a, j, f in zip(r.arm_names, r.arm_joints, r.ee_frames)],
                         "descriptor": str(r.descriptor_path), "model": str(r.model_path)})
    if json:
        print_json(rows)
        return
    folders = sorted({str(Path(row["descriptor"]).parent) for row in rows})
    t = Table(title="shipped robots", caption=f"descriptors in {', '.join(folders)}")  # the names stay readable
    for col in ("name", "DOF", "arm 1", "arm 2", "descriptor"):
        t.add_column(col, overflow="fold")
    for row in rows:
        arms = [f"{a['name']}: {len(a['joints'])} joints → {a['end_effector']}" for a in row["arms"]]
        t.add_row(row["name"], str(row["dof"]), *arms, Path(row["descriptor"]).name)
    Console(width=200 if wide else None).print(t)


def parse_q(text: str, robot: Robot, source: str) -> np.ndarray:
    """Θ from 'v1,...,vn' [rad]; InputError naming ``source`` on a wrong length or a non-number."""
    import numpy as np

    parts = [p.strip() for p in text.split(",") if p.strip()]
    if not parts:  # --q "" is not "home": say what is expected
        raise InputError(source, "", f"{robot.n} comma-separated numbers [rad] for {', '.join(robot.joint_names)}",
                         repr(text))
    try:
        values = np.array([float(p) for p in parts])
    except ValueError:
        raise InputError(source, "", f"{robot.n} comma-separated numbers [rad] for {', '.join(robot.joint_names)}",
                         repr(text)) from None
    return robot.check_theta(values, source=source)


def read_q_file(path: Path, robot: Robot) -> list[np.ndarray]:
    """One configuration per line (comma-separated); blank lines and # comments are skipped."""
    if not path.is_file():
        raise InputError(path, "", "an existing file with one comma-separated configuration per line")
    from cdtsqp.data.yaml_io import read_text  # size and UTF-8 limits of every user file

    out = []
    for i, line in enumerate(read_text(path, InputError, "text file of configurations").splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if line:
            out.append(parse_q(line, robot, f"{path}, line {i}"))
    if not out:
        raise InputError(path, "", "at least one configuration line")
    return out


def kinematics_doc(robot: Robot, theta: np.ndarray, c: Cdts) -> dict:
    """x1, x2, x_r, x_a and their Jacobians, plus every primitive (value and Jacobian)."""
    from cdtsqp.cdts.primitives import PRIMITIVES

    doc = {"q": theta, "x1": c.x1, "x2": c.x2, "x_r": c.x_r, "x_a": c.x_a,
           "J1": c.J1, "J2": c.J2, "J_r": c.J_r, "J_a": c.J_a}
    for name, P in PRIMITIVES.items():
        p = P()
        doc[name] = {"value": p.value(c), "jacobian": p.jacobian(c), "unit": p.unit}
    return doc


def kinematics(
    robot: Annotated[str, typer.Argument(help="a shipped robot name or a descriptor path")],
    q: Annotated[Optional[str], typer.Option("--q", help="Θ as 'v1,...,vn' [rad] (default: home)")] = None,
    q_file: Annotated[Optional[Path], typer.Option("--q-file", help="one configuration per line")] = None,
    json: Annotated[bool, typer.Option("--json", help="print JSON (a list with --q-file)")] = False,
) -> None:
    """Print x1, x2, x_r, x_a, the primitives and all Jacobians at a configuration."""
    import numpy as np

    from cdtsqp.cdts.primitives import PRIMITIVES
    from cdtsqp.cdts.space import cdts
    from cdtsqp.robot.kinematics import arm_poses
    from cdtsqp.robot.model import load_robot

    with user_errors():
        r = load_robot(robot)
        if q is not None and q_file is not None:
            raise InputError("--q/--q-file", "", "one of --q or --q-file, not both")
        thetas = read_q_file(q_file, r) if q_file is not None else [parse_q(q, r, "--q") if q is not None else r.q_home.copy()]
        docs = [kinematics_doc(r, th, cdts(arm_poses(r, th))) for th in thetas]
    if json:
        print_json(docs if q_file is not None else docs[0])
        return
    console = Console()
    np.set_printoptions(precision=6, suppress=True, linewidth=150)
    for doc in docs:
        t = Table(title=f"{r.name} at q = {np.array2string(doc['q'], precision=4)}")
        t.add_column("quantity")
        t.add_column("value (DQ order η, μ1, μ2, μ3, η', μ1', μ2', μ3')", overflow="fold")
        for key in ("x1", "x2", "x_r", "x_a"):
            t.add_row(key, np.array2string(doc[key]))
        for name in PRIMITIVES:
            t.add_row(f"{name} [{doc[name]['unit']}]", np.array2string(doc[name]["value"]))
        console.print(t)
        for key in ("J1", "J2", "J_r", "J_a"):
            console.print(f"[bold]{key}[/bold] (8×{r.n}, columns {', '.join(r.joint_names)})")
            console.print(np.array2string(doc[key]), highlight=False)
