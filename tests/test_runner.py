"""The control loop: a NaN during a run stops it at that tick with a message, keeping the log."""

from pathlib import Path

import numpy as np
import yaml
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp.recording.reader import read_recording
from cdtsqp.run.runner import run
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.sim.kinematic import KinematicSim

TASKS = Path(__file__).resolve().parents[1] / "tasks"


class FlakySensor(KinematicSim):
    """A kinematic robot whose encoders return NaN from tick ``bad_tick`` on."""

    def __init__(self, robot, bad_tick):
        super().__init__(robot)
        self.bad_tick, self.k = bad_tick, 0

    def step(self, qdot, dt):
        q = super().step(qdot, dt)
        self.k += 1
        if self.k >= self.bad_tick:
            q = q.copy()
            q[3] = np.nan
        return q


def test_nan_measurement_stops_the_run_at_that_tick_and_keeps_the_log():
    s = load_scenario(TASKS / "nao_tray.yaml")
    res = run(s, "qp-sri", simulator=FlakySensor(s.robot, bad_tick=40))
    assert res.log.ticks == 40 and res.stopped and "tick 40" in res.stopped
    assert s.robot.joint_names[3] in res.stopped
    assert np.all(np.isfinite(res.log.q)) and np.all(np.isfinite(res.log.qdot))
    assert res.log.events[-1].level == "error" and "tick 40" in res.summary.verdict


def test_a_run_stopped_by_nan_still_writes_its_recording(tmp_path, monkeypatch):
    import cdtsqp.run.runner as runner_mod

    real = runner_mod.make_simulator
    monkeypatch.setattr(runner_mod, "make_simulator", lambda robot, cfg, source="": FlakySensor(robot, 25))
    data = yaml.safe_load((TASKS / "nao_tray.yaml").read_text())
    data["output"] = str(tmp_path)
    spec = tmp_path / "s.yaml"
    spec.write_text(yaml.safe_dump(data))
    r = CliRunner().invoke(app, ["run", str(spec), "-c", "cf-sri"])
    monkeypatch.setattr(runner_mod, "make_simulator", real)
    assert r.exit_code == 0, r.output
    assert "stopped early" in r.output and "tick 25" in r.output
    rec = next(tmp_path.glob("*.rrd"))
    assert read_recording(rec).ticks == 25


def test_control_step_state_is_per_instance():
    s = load_scenario(TASKS / "nao_tray.yaml")
    a, b = s.control_step("qp-sri"), s.control_step("qp-sri")
    qa = a(s.theta0).command.qdot
    for _ in range(5):
        b(s.theta0 + 0.01)
    np.testing.assert_allclose(a(s.theta0).command.qdot, qa, atol=1e-10)


def test_manipulability_secondary_task_raises_manipulability(tmp_path):
    """Law (8) with the manipulability task in the null space of a 9-DOF main task."""
    data = yaml.safe_load((TASKS / "nao_tray_physical.yaml").read_text())
    data["tasks"] = [t for t in data["tasks"] if t.get("priority", 1) == 1]  # the main task alone
    data["tasks"][0]["target"]["position"] = [0.02, 0.0, 0.03]  # [m] the target this test was written for
    data["tasks"].append({"name": "manip", "primitive": "manipulability", "gain": 1.0, "priority": 2,
                          "target": {"value": 1.0}})
    # an uneven start: at mirrored configurations the one free direction is antisymmetric and the
    # manipulability gradient symmetric, so nothing could be gained there
    data.update(duration=0.5, simulator={"type": "kinematic"},
                initial={"LShoulderPitch": 0.7, "LShoulderRoll": 0.2, "LElbowRoll": -0.7, "RShoulderPitch": 0.9,
                         "RShoulderRoll": -0.05, "RElbowRoll": 1.0, "RWristYaw": 0.3})
    spec = tmp_path / "m.yaml"
    spec.write_text(yaml.safe_dump(data))
    s0 = next(t for t in load_scenario(spec).tasks if t.name == "manip").value(load_scenario(spec).theta0)
    data["tasks"][-1]["target"]["value"] = 1.2 * s0  # ask for 20 % more than at the start
    spec.write_text(yaml.safe_dump(data))
    s = load_scenario(spec)
    manip = next(t for t in s.tasks if t.name == "manip")
    res = run(s, "cf-pinv")  # the paper's law (8)
    assert res.stopped is None and res.log.ticks == 100
    assert manip.value(res.log.q[-1]) > manip.value(res.log.q[0])
    # the main task is undisturbed: its error decays as without the secondary task
    data["tasks"] = [t for t in data["tasks"] if t["name"] != "manip"]
    spec.write_text(yaml.safe_dump(data))
    ref = run(load_scenario(spec), "cf-pinv")
    np.testing.assert_allclose(res.log.err[:, :3], ref.log.err, rtol=0.05, atol=1e-4)
    assert manip.value(res.log.q[-1]) > manip.value(ref.log.q[-1])  # the gain is the secondary task's
