"""Warm-up steps (serve --warm-us, cdtsqp/service/warmup.py): when they run, and that they change no command."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cdtsqp.data import TASKS_DIR
from cdtsqp.errors import InputError
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.service.client import Client
from cdtsqp.service.protocol import Tick
from cdtsqp.service.server import Service, ServiceConfig
from cdtsqp.service.session import Session
from cdtsqp.service.warmup import Pace, WarmStep, next_warm_up


def test_the_pace_learns_the_period_and_wants_a_gap_of_two_leads():
    p = Pace()
    assert p.due(1e-3) is None  # no tick yet
    late = [0.0, 0.0, 0.0012, 0.0, 0.0003, 0.0, 0.0, 0.0021, 0.0, 0.0004, 0.0, 0.0] * 2  # a tick is read late, never early
    for k, d in enumerate(late):
        p.arrived(0.005 * k + d)
    assert p.period == pytest.approx(0.005) and p.next == pytest.approx(0.005 * len(late))
    assert p.due(1e-3) == pytest.approx(0.005 * len(late) - 1e-3)
    assert p.due(3e-3) is None  # 5 ms < two leads of 3 ms: no idle gap to fill
    p.warmed = True
    assert p.due(1e-3) is None  # once per tick
    t = 0.005 * len(late) + 0.05
    p.arrived(t)  # a pause of 50 ms: one long gap, the median period does not move
    assert p.period == pytest.approx(0.005) and p.next == pytest.approx(t + 0.005)
    for k in range(1, 7):
        p.arrived(t + 0.002 * k)  # a new rate: the median follows within half of GAPS ticks
    assert p.period == pytest.approx(0.002) and p.next == pytest.approx(t + 0.014)


@pytest.mark.parametrize("spec, controller", [("nao_tray", "qp-sri"), ("nao_tray_priority", "qp-sri"),
                                              ("nao_tray_table", "qp-dls"), ("panda_circle", "qp-sri"),
                                              ("panda_swap", "qp-dls")])
def test_warm_up_steps_between_ticks_change_no_command(spec, controller):
    """The warm-up step runs the same controller on a second ControlStep over the session's task
    list (a trajectory, velocity dampers, a strict QP): the session's commands stay bit for bit
    those of a session without warm-ups, and every warm-up ran."""
    s = load_scenario(TASKS_DIR / f"{spec}.yaml")
    plain = Session("a", s, controller, Path("unused.rrd"), 10**6, 0.0)
    warmed = Session("b", s, controller, Path("unused.rrd"), 10**6, 0.0, warm=True)
    assert plain.warm_step is None and warmed.warm_step is not None
    q = s.theta0.copy()
    for k in range(40):
        tick = Tick(type="tick", session="x", seq=k, t=k * s.dt, q=q.tolist())
        a, b = plain.tick(tick, 0.0), warmed.tick(tick, 0.0)
        assert a["qdot"] == b["qdot"] and a["diagnostics"]["x_r"] == b["diagnostics"]["x_r"], k
        warmed.warm_step(warmed.last_q + 0.01 * np.sin(k))  # another Θ than the next tick's
        q = np.clip(q + s.dt * np.array(a["qdot"]), s.robot.q_min, s.robot.q_max)
    assert warmed.warm_step.count == 40 and warmed.warm_step.failed is None


def test_a_served_session_gets_its_warm_ups_and_the_commands_of_the_controller(tmp_path):
    tray = load_scenario(TASKS_DIR / "nao_tray.yaml")
    svc = Service(tray, ServiceConfig(bind="udp://127.0.0.1:*", record=False, warm_us=2000, controller="qp-sri"))
    reports = []
    runner = threading.Thread(target=lambda: reports.append(svc.serve(handle_signals=False)))
    runner.start()
    try:
        ref = tray.control_step("qp-sri")
        with Client(svc.endpoint, timeout=5) as c:
            c.hello(tray.robot.name, tray.robot.joint_names)
            q, start = tray.theta0.copy(), time.perf_counter()
            for k in range(30):  # 100 Hz: a 10 ms period, far more than two leads
                time.sleep(max(start + 0.01 * k - time.perf_counter(), 0.0))
                cmd = c.tick(q, k * tray.dt)
                assert np.array_equal(cmd.qdot, ref(q).command.qdot), k
                q = np.clip(q + tray.dt * cmd.qdot, tray.robot.q_min, tray.robot.q_max)
            (session,) = svc.sessions.values()
            assert session.pace.period == pytest.approx(0.01, rel=0.3)
            assert session.warm_step.count >= 15, session.warm_step.count  # most gaps had one (a loaded machine: not all)
            session.warm_step._step = lambda theta: 1 / 0  # a warm-up that fails turns warm-ups off, not the ticks
            for k in range(30, 36):
                time.sleep(0.01)
                assert c.tick(q, k * tray.dt).status == 0
            assert session.warm_step.failed.startswith("ZeroDivisionError") and session.warm_ups >= 15
            warm_ups = session.warm_ups
    finally:
        svc.stop()
        runner.join(30)
    assert reports[0].warm_ups == warm_ups  # the report counts them (cdtsqp serve prints it)


def test_next_warm_up_takes_the_earliest_session_and_skips_those_without():
    class S:
        def __init__(self, last, period, warm=True):
            self.pace, self.last_q = Pace(), np.zeros(1)
            self.pace.next, self.pace.period, self.pace.warmed = last + period, period, False
            self.warm_step = WarmStep(lambda theta: None) if warm else None

    a, b, c = S(1.0, 0.01), S(1.0, 0.005), S(0.0, 0.005, warm=False)
    assert next_warm_up([a, b, c], 1e-3) == (pytest.approx(1.004), b)
    assert next_warm_up([c], 1e-3) is None
    b.warm_step.failed = "ZeroDivisionError"  # a session whose warm-ups failed is skipped
    assert next_warm_up([a, b], 1e-3) == (pytest.approx(1.009), a)


def test_warm_us_out_of_range_is_refused():
    tray = load_scenario(TASKS_DIR / "nao_tray.yaml")
    with pytest.raises(InputError, match="--warm-us"):
        Service(tray, ServiceConfig(bind="udp://127.0.0.1:*", record=False, warm_us=-1))
