"""In MuJoCo (gravity, servos, the same capsules as contact geometry) the swap and the table
scenarios under their QP controller end with no contact between the guarded bodies: none
between the two Pandas' arms, none between the NAO's arms and a table box added to its scene
(top at the spec's plane). One short run each; the closed form on the swap, for contrast, does
make the arms touch."""

from __future__ import annotations

import dataclasses
import shutil

import mujoco
import numpy as np
import pytest
import yaml

from cdtsqp.data import ROBOTS_DIR, TASKS_DIR
from cdtsqp.run.runner import run
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.sim import make_simulator

TABLE = '<geom name="table" type="box" pos="0.17 0 -0.045" size="0.15 0.3 0.025" contype="1" conaffinity="6"/>'


def _scenario(path, seconds):
    s = load_scenario(path)
    s.spec.duration = seconds
    s = dataclasses.replace(s, ticks=int(round(seconds / s.dt)))
    return s


def _contacts(sim, a, b) -> int:
    """Contacts (penetrating) between geoms whose names satisfy a and b."""
    m, d = sim.model, sim.data
    n = 0
    for c in d.contact[: d.ncon]:
        g1, g2 = m.geom(c.geom1).name, m.geom(c.geom2).name
        if c.dist < 0 and ((a(g1) and b(g2)) or (a(g2) and b(g1))):
            n += 1
    return n


def _run_counting(s, controller, a, b):
    sim = make_simulator(s.robot, {"type": "mujoco"}, source=str(s.path))
    seen = []
    res = run(s, controller, simulator=sim, on_tick=lambda k: seen.append(_contacts(sim, a, b)))
    return res, int(np.sum(seen))


def test_swap_in_mujoco_without_contact_between_the_arms():
    s = _scenario(TASKS_DIR / "panda_swap.yaml", 3.0)
    arm1, arm2 = (lambda g: g.startswith("arm1_")), (lambda g: g.startswith("arm2_"))
    res, touching = _run_counting(s, "qp-dls", arm1, arm2)
    assert res.stopped is None and res.summary.fallbacks == 0
    print(f"\nswap qp-dls in MuJoCo: {touching} contact-ticks between the arms; "
          f"swap error {res.summary.tasks[0].final_error:.3g} m")
    assert touching == 0
    assert res.summary.tasks[0].final_error < 0.05  # it did swap (most of the way in 3 s)
    _, cf_touching = _run_counting(s, "cf-dls", arm1, arm2)
    print(f"swap cf-dls in MuJoCo: {cf_touching} contact-ticks")
    assert cf_touching > 0


def test_table_in_mujoco_without_contact_between_arms_and_table(tmp_path):
    for f in ("nao_h25.xml", "nao_h25.yaml"):
        shutil.copy(ROBOTS_DIR / f, tmp_path / f)
    xml = (tmp_path / "nao_h25.xml").read_text()
    head, tail = xml.rsplit("<worldbody>", 1)  # (the header comment names the tag too)
    (tmp_path / "nao_h25.xml").write_text(head + "<worldbody>\n    " + TABLE + tail)
    spec = yaml.safe_load((TASKS_DIR / "nao_tray_table.yaml").read_text())
    spec["robot"] = str(tmp_path / "nao_h25.yaml")
    path = tmp_path / "nao_tray_table.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    s = _scenario(path, 2.5)
    table, arm = (lambda g: g == "table"), (lambda g: g.endswith("_geom"))
    m = make_simulator(s.robot, {"type": "mujoco"}).model
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table") >= 0
    res, touching = _run_counting(s, "qp-dls", table, arm)
    print(f"\ntable qp-dls in MuJoCo: {touching} contact-ticks between arms and table; "
          f"min margin {res.summary.constraints[0].min_margin:.3g} m")
    assert res.stopped is None and touching == 0
    _, cf_touching = _run_counting(s, "cf-dls", table, arm)
    print(f"table cf-dls in MuJoCo: {cf_touching} contact-ticks")
    assert cf_touching > 0
