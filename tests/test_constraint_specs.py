"""The spec's ``constraints:`` list: built into constraint objects, names checked against the model,
every mistake a SpecError naming file and field; closed-form controllers ignore the constraints."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from cdtsqp.data import TASKS_DIR
from cdtsqp.errors import SpecError
from cdtsqp.limits.collision import CapsulePairs, CapsuleScene
from cdtsqp.scenario.scenario import load_scenario

SPEC = TASKS_DIR / "nao_tray_table.yaml"


def write(tmp_path, mutate):
    data = yaml.safe_load(SPEC.read_text())
    mutate(data)
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def test_the_shipped_constraints_are_built():
    s = load_scenario(SPEC)
    assert [k.name for k in s.constraints] == ["arms_above_table", "tray_above_table"]
    table = s.constraints[0]
    assert isinstance(table, CapsuleScene) and len(table.entries) == 2 * 10  # 5 capsules per arm, 2 end spheres
    swap = load_scenario(TASKS_DIR / "panda_swap.yaml").constraints[0]
    assert isinstance(swap, CapsulePairs) and len(swap.entries) == 11 * 11  # every capsule of arm 1 × arm 2


ARM_BODY = {"name": "c", "kind": "arm_body", "eta": 5.0, "influence": 0.05, "d_safe": 0.01}
BAD = {
    "unknown geom": (lambda d: d["constraints"].append({**ARM_BODY, "geoms": ["LHand"]}), "constraints[2].geoms[0]"),
    "unknown body": (lambda d: d["constraints"].append({**ARM_BODY, "body": ["head"]}), "constraints[2].body[0]"),
    "unknown arm": (lambda d: d["constraints"].append({**ARM_BODY, "arms": ["middle"]}), "constraints[2].arms[0]"),
    "unknown kind": (lambda d: d["constraints"][0].update(kind="arm_table"), "constraints[0].kind"),
    "field of another kind": (lambda d: d["constraints"][0].update(min=0.1), "constraints[0]"),
    "eta not positive": (lambda d: d["constraints"][0].update(eta=0.0), "constraints[0].eta"),
    "influence below d_safe": (lambda d: d["constraints"][0].update(influence=0.001), "constraints[0].influence"),
    "no plane": (lambda d: d["constraints"][0].pop("planes"), "constraints[0]"),
    "zero normal": (lambda d: d["constraints"][1]["planes"][0].update(normal=[0, 0, 0]), "constraints[1].planes[0].normal"),
    "repeated name": (lambda d: d["constraints"][1].update(name="arms_above_table"), "constraints"),
    "cone influence ≥ angle": (lambda d: d["constraints"].append(
        {"name": "cone", "kind": "absolute_orientation", "angle": 0.1, "eta": 5.0, "influence": 0.2}),
        "constraints[2].influence"),
    "relative distance min ≥ max": (lambda d: d["constraints"].append(
        {"name": "w", "kind": "relative_distance", "min": 0.3, "max": 0.2, "eta": 5.0, "influence": 0.01}),
        "constraints[2]"),
    "nothing to guard": (lambda d: d["constraints"].append({**ARM_BODY, "exclude": ["torso_chest", "torso_belly"]}),
                         "constraints[2]"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_constraints_name_file_and_field(tmp_path, case):
    mutate, field = BAD[case]
    path = write(tmp_path, mutate)
    with pytest.raises(SpecError) as exc:
        load_scenario(path)
    assert exc.value.field.startswith(field), (exc.value.field, str(exc.value))
    assert str(path) in str(exc.value)


def test_closed_form_ignores_the_constraints_and_the_qp_does_not():
    s = load_scenario(SPEC)
    cons = list(s.constraints)
    th = s.theta0.copy()
    with_c = [s.control_step(n) for n in ("cf-dls", "qp-dls")]
    s.constraints.clear()
    without = [s.control_step(n) for n in ("cf-dls", "qp-dls")]
    s.constraints.extend(cons)
    # drive to a configuration where the table constraint is active
    for _ in range(800):  # (both closed forms in step: their warm SVDs see the same matrices)
        a, b = with_c[0](th).command.qdot, without[0](th).command.qdot
        assert np.array_equal(a, b)  # the closed form: the same command with or without
        if cons[0].min_margin() < 0.0:  # the closed form goes through the table
            break
        th = th + a * s.dt
    assert cons[0].min_margin() < 0.0
    q, f = with_c[1](th).command, without[1](th).command
    assert np.linalg.norm(q.qdot - f.qdot) > 1e-6  # the QP: the rows change the command


def test_cli_validate_names_the_constraints_and_refuses_a_bad_geom(tmp_path):
    from cdtsqp.cli.main import app
    from typer.testing import CliRunner

    r = CliRunner().invoke(app, ["validate", "panda_swap"])
    assert r.exit_code == 0 and "1 constraints (QP only)" in r.output, r.output
    path = write(tmp_path, lambda d: d["constraints"].append({**ARM_BODY, "geoms": ["LHand"]}))
    r = CliRunner().invoke(app, ["validate", str(path)])
    assert r.exit_code == 2 and "constraints[2].geoms[0]" in r.output and "LForeArm_geom" in r.output, r.output
