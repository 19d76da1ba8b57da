"""The carried payload (``grasp: carried``, docs/design.md §6): the wrists really carry its weight,
it moves with the hands, and the paper's 9-DOF tray task converges while carrying it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from cdtsqp.errors import SpecError
from cdtsqp.robot.model import load_robot
from cdtsqp.run.runner import run
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.sim import make_simulator

TASKS = Path(__file__).resolve().parents[1] / "tasks"
DT = 0.005  # [s]
G = 9.81  # [m/s²]


@pytest.fixture(scope="module")
def nao():
    return load_robot("nao_h25")


def _hold(sim, theta, ticks):
    sim.reset(theta)
    for _ in range(ticks):
        sim.step(np.zeros(sim.n), DT)


def test_carried_payload_loads_each_shoulder_with_half_its_weight(nao):
    """Static balance about each ShoulderPitch axis (world y, the first joint of its arm): the servo
    holds (m/2) g times its half's lever arm in x more than without the tray."""
    theta = load_scenario(TASKS / "nao_tray_physical.yaml").theta0
    mass = 0.2  # [kg]
    sim = make_simulator(nao, {"type": "mujoco", "disturbance": {"payload": {"mass": mass, "grasp": "carried"}}})
    free = make_simulator(nao, {"type": "mujoco"})
    _hold(sim, theta, 300), _hold(free, theta, 300)  # 1.5 s: the servos settle under the load
    m, d = sim.model, sim.data
    halves = [m.body(f"cdtsqp_tray_half{k}").id for k in (1, 2)]
    assert m.body_mass[halves].sum() == pytest.approx(mass)
    hands = [m.site(s).id for s in nao.ee_frames]
    sim.reset(theta)  # where the halves are grasped: a third of the way from each hand to the centre
    centre = 0.5 * (d.site_xpos[hands[0]] + d.site_xpos[hands[1]])
    for k in (0, 1):
        np.testing.assert_allclose(d.xipos[halves[k]], d.site_xpos[hands[k]] + (centre - d.site_xpos[hands[k]]) / 3,
                                   atol=1e-12)
    for _ in range(300):
        sim.step(np.zeros(sim.n), DT)
    for name in ("LShoulderPitch", "RShoulderPitch"):
        j = m.joint(name)
        dof = m.jnt_dofadr[j.id]
        half = halves[0] if name[0] == "L" else halves[1]
        lever = d.xipos[half][0] - d.xanchor[j.id][0]  # [m] the half's mass ahead of the axis
        extra = d.qfrc_actuator[dof] - free.data.qfrc_actuator[free.model.joint(name).dofadr[0]]  # [N m]
        print(f"{name}: extra servo torque {extra:.4f} N m, (m/2) g x = {mass / 2 * G * lever:.4f} N m")
        assert lever > 0.1 and extra == pytest.approx(-mass / 2 * G * lever, rel=0.05)


def test_carried_halves_move_rigidly_with_their_hands(nao):
    sim = make_simulator(nao, {"type": "mujoco", "disturbance": {"payload": {"mass": 0.1, "grasp": "carried"}}})
    theta = load_scenario(TASKS / "nao_tray_physical.yaml").theta0
    sim.reset(theta)
    m, d = sim.model, sim.data

    def offsets():
        return [d.xmat[m.site_bodyid[m.site(s).id]].reshape(3, 3).T
                @ (d.xipos[m.body(f"cdtsqp_tray_half{k + 1}").id] - d.xpos[m.site_bodyid[m.site(s).id]])
                for k, s in enumerate(nao.ee_frames)]
    start = offsets()
    for _ in range(100):
        sim.step(np.full(sim.n, 0.2), DT)  # [rad/s] every joint: the arms move, the hands turn
    for a, b in zip(start, offsets()):
        np.testing.assert_allclose(a, b, atol=1e-9)  # fixed in the hand's frame
    with pytest.raises(SpecError, match=r"simulator\.disturbance\.payload\.grasp.*rigid.*carried"):
        make_simulator(nao, {"type": "mujoco", "disturbance": {"payload": {"mass": 0.1, "grasp": "glued"}}})


@pytest.mark.parametrize("controller", ["cf-sri", "qp-sri"])
def test_the_paper_tray_task_converges_carrying_the_payload(tmp_path, controller):
    """tasks/nao_tray_physical.yaml (9-DOF main task, gradient-projection joint-limit avoidance,
    noise, 0.1 kg carried tray), shortened for CI: a 1 cm lift at K = 2 1/s for 2 s."""
    data = yaml.safe_load((TASKS / "nao_tray_physical.yaml").read_text())
    data.update(duration=2.0, robot="nao_h25")
    data.pop("reach")
    for t in data["tasks"]:
        if t.get("priority", 1) == 1:
            t["gain"] = 2.0  # [1/s]
    data["tasks"][0]["target"]["position"] = [0.0, 0.0, 0.01]  # [m] relative to the start
    assert data["simulator"]["disturbance"]["payload"] == {"mass": 0.1, "grasp": "carried"}
    spec = tmp_path / "short.yaml"
    spec.write_text(yaml.safe_dump(data))
    s = load_scenario(spec)
    res = run(s, controller)
    assert res.stopped is None and res.failed is None and res.log.ticks == 400
    assert res.summary.converged, res.summary.verdict
    assert res.log.err[-1, 0] <= 2e-3  # [m] the tray position, within its tolerance
    assert res.log.meta.payload == [0.06, 0.12, 0.005]  # the recording draws it
    assert abs(res.simulator.model.body("cdtsqp_tray_half1").mass[0] - 0.05) < 1e-12
