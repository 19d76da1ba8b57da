"""`cdtsqp robots` and `cdtsqp kinematics`: the shipped robots, and the CDTS at given configurations."""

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


def robots(json: Annotated[bool, typer.Option("--json", help="print JSON")] = False, wide: Wide = False) -> None:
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
