"""Moving targets with feed-forward (docs/design.md §4.1): f is the reference's own rate, the QP
with feed-forward ≡ the closed form when no bound is active, and tracking decays like the
constant-target case with f and lags by about ‖ḣ_des‖/K without it — on both robots."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cdtsqp import dq
from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.cdts.space import cdts
from cdtsqp.control.config import ClosedFormConfig, QpConfig
from cdtsqp.control.step import ControlStep
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import load_robot
from cdtsqp.tasks import PrimitiveTask, Target
from cdtsqp.tasks.trajectory import Circle, Waypoints

NAO_START = {"LShoulderPitch": 0.8, "LShoulderRoll": 0.1, "LElbowRoll": -0.9,
             "RShoulderPitch": 0.8, "RShoulderRoll": -0.1, "RElbowRoll": 0.9}
ROBOTS = ("nao_h25", "panda_dual")
K = 10.0  # [1/s]
DT = 0.005  # [s]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(request.param)


def start(robot, rng) -> np.ndarray:
    """A reachable start: the NAO's tray grasp or the Panda's home, perturbed by ≤ 0.05 rad."""
    theta = robot.q_home.copy()
    if robot.name == "nao_h25":
        for j, v in NAO_START.items():
            theta[robot.joint_names.index(j)] = v
    return theta + rng.uniform(-0.05, 0.05, robot.n)


def moving_path(rng, robot, theta, shape: str, offset: float = 0.0):
    """A random smooth reference from the start: the Panda's box pose, the NAO's tray position
    (its 10 joints are near-singular for a full tray pose: the square task of nao_tray.yaml).
    A circle (radius 1–3 cm, period 2–5 s, a random plane) or 3 quintic waypoints (±2 cm,
    ≤ 0.2 rad); ``offset`` [m] moves the first waypoint away from the start (an initial error)."""
    x0 = cdts(arm_poses(robot, theta)).x_a
    kind = "pose" if robot.name == "panda_dual" else "translation"
    h0 = x0 if kind == "pose" else dq.translation_quat(x0)
    if shape == "circle":
        return Circle(kind, h0, rng.uniform(0.01, 0.03), rng.uniform(2.0, 5.0), rng.normal(size=3))
    pts = [rng.normal(size=3) * offset / math.sqrt(3)] + [rng.uniform(-0.02, 0.02, 3) for _ in range(2)]
    rots = [np.array([1.0, 0, 0, 0])] + [dq.quat_axis_angle(rng.normal(size=3), rng.uniform(0, 0.2)) for _ in range(2)]
    if kind == "pose":
        values = [dq.mul(x0, dq.from_rt(r, p)) for r, p in zip(rots, pts)]
    else:
        values = [h0 + np.r_[0.0, p] for p in pts]
    times = np.cumsum([0.0, rng.uniform(0.3, 0.5), rng.uniform(0.3, 0.5)])
    return Waypoints(kind, times, np.array(values), "quintic")


def tasks_for(robot, theta, ref, feedforward=True, gain=K):
    """The box/tray moves along ``ref``; the grasp holds (Panda: absolute + relative pose, 12 of
    14 joints; NAO: absolute translation + relative distance + relative orientation, 7 of 10)."""
    c = cdts(arm_poses(robot, theta))
    prim = "absolute_pose" if robot.name == "panda_dual" else "absolute_translation"
    moving = PrimitiveTask("box", prim, ref.at(0.0)[0], gain=gain)
    moving.trajectory, moving.feedforward = ref, feedforward
    if robot.name == "panda_dual":
        return [PrimitiveTask("grasp", "relative_pose", c.x_r, gain=gain), moving]
    return [moving, PrimitiveTask("apart", "relative_distance", PRIMITIVES["relative_distance"]().value(c), gain=gain),
            PrimitiveTask("mirror", "relative_orientation", c.x_r[:4], gain=gain)]


def test_feedforward_is_the_references_rate_and_the_python_path_agrees(robot):
    """f = ∂e/∂t at fixed Θ (central differences of the reference, to 1e-6), in the kernel's
    merged K e + f and on the Python path."""
    rng = np.random.default_rng(1)
    worst = 0.0
    for trial in range(10):
        theta = start(robot, rng)
        ref = moving_path(rng, robot, theta, "circle" if trial % 2 else "waypoints", offset=0.01)
        on = ControlStep(robot, tasks_for(robot, theta, ref), ClosedFormConfig(inversion="dls"), DT)
        off = ControlStep(robot, tasks_for(robot, theta, ref), ClosedFormConfig(inversion="dls", feedforward=False), DT)
        for t in rng.uniform(0.0, 1.0, 5):
            on.time = off.time = t
            c = on.tracker.track(robot, theta)
            f = on.problem(c, theta)[0].levels[0][0].e - off.problem(c, theta)[0].levels[0][0].e
            box = on.tasks[-1] if robot.name == "panda_dual" else on.tasks[0]
            rows = slice(8, 16) if robot.name == "panda_dual" else slice(0, 4)
            d = 1e-6
            ep, em = (box.with_coefficients(ref.at(t + s)[0]).terms(c, theta).e for s in (d, -d))
            fd = (ep - em) / (2 * d)
            np.testing.assert_allclose(f[rows], fd, rtol=0, atol=1e-6)
            others = np.delete(f, np.arange(f.size)[rows])
            assert np.abs(others).max() == 0.0  # only the moving task gets a feed-forward
            worst = max(worst, np.abs(f[rows] - fd).max())
            # the Python path: e + f/K, so K e + f is the kernel's merged row
            terms, err = on._moving.terms(on.tasks, c, theta, t)
            ke = np.concatenate([tt.gain * tt.e for tt in terms])
            np.testing.assert_allclose(ke, on.problem(c, theta)[0].levels[0][0].e, rtol=0, atol=1e-12)
            np.testing.assert_allclose(err, on.problem(c, theta)[1], rtol=0, atol=1e-12)
    assert worst < 1e-6


def test_qp_with_feedforward_equals_the_closed_form_when_no_bound_is_active(robot):
    """The solver runs at every tick (no shortcut); DLS on both sides; q̇ strictly inside the box."""
    rng = np.random.default_rng(2)
    checked = 0
    for trial in range(6):
        theta = start(robot, rng)
        ref = moving_path(rng, robot, theta, "circle" if trial % 2 else "waypoints")
        qp = ControlStep(robot, tasks_for(robot, theta, ref, gain=1.0),
                         QpConfig(damping="dls", shortcut=False, **{"lambda": 1e-3}), DT)
        cf = ControlStep(robot, tasks_for(robot, theta, ref, gain=1.0),
                         ClosedFormConfig(inversion="dls", **{"lambda": 1e-3}), DT)
        for _ in range(15):
            a, b = qp(theta), cf(theta)
            lb, ub = qp.box(theta)
            q = a.command.qdot
            assert a.command.status == "ok" and not a.command.fallback and a.command.solve_us > 0
            assert (q > lb + 1e-6).all() and (q < ub - 1e-6).all()
            np.testing.assert_allclose(q, b.command.qdot, rtol=0, atol=1e-7 * max(1.0, np.abs(q).max()))
            theta = theta + DT * b.command.qdot
            checked += 1
    assert checked == 90


def episode(robot, theta, ref, feedforward, seconds):
    """Closed-form DLS (λ 1e-4) integrated kinematically; ‖e‖ of the moving task per tick."""
    step = ControlStep(robot, tasks_for(robot, theta, ref, feedforward), ClosedFormConfig(inversion="dls"), DT)
    k = 1 if robot.name == "panda_dual" else 0
    out = []
    for _ in range(int(round(seconds / DT))):
        res = step(theta)
        out.append(res.err_norms[k])
        theta = theta + DT * res.command.qdot
    return np.array(out)


def test_tracking_decays_like_a_constant_target_with_feedforward_and_lags_without(robot):
    """26 random smooth references per robot (13 circles, 13 waypoint paths starting 1 cm off):
    with f, ‖e(t)‖ ≤ 2 e^(−Kt) ‖e(0)‖ + a discretisation term; without, a circle's error settles
    at the lag of ė = −K e + f, ‖f‖/√(K² + ω²), with ‖f‖ = ‖ḣ_des‖ (ρω for a translation, ½ρω for
    a pose: the dual part of h* ḣ_des)."""
    rng = np.random.default_rng(3)
    t = DT * np.arange(int(round(0.8 / DT)))
    for trial in range(26):
        theta = start(robot, rng)
        kind = "circle" if trial % 2 else "waypoints"
        ref = moving_path(rng, robot, theta, kind, offset=0.01)
        e = episode(robot, theta.copy(), ref, True, 0.8)
        speed = max(np.linalg.norm(ref.at(s)[1]) for s in t)
        # Euler's error per tick is O(dt² ‖ḧ_des‖), over the 1/K memory of ė = −K e: O(dt ‖ḣ_des‖)
        bound = 2.0 * np.exp(-K * t) * e[0] + DT * speed
        assert (e <= bound).all(), (kind, trial, float(np.max(e - bound)))
        if kind == "circle":
            lag = episode(robot, theta.copy(), ref, False, 0.8)
            expected = np.linalg.norm(ref.at(0.0)[1]) / math.hypot(K, ref.omega)
            settled = lag[t > 5.0 / K]
            assert np.all(np.abs(settled / expected - 1.0) < 0.1), (trial, settled.min() / expected,
                                                                    settled.max() / expected)
            assert e[t > 5.0 / K].max() < 0.1 * expected  # feed-forward removes the lag


def test_panda_circle_tracks_the_box_below_a_millimetre_with_feedforward(tmp_path):
    """tasks/panda_circle.yaml under QP-SRI: box position error < 1 mm RMS after the first second,
    no limit violated; without feed-forward it lags by about ‖ṗ_des‖/K = 15.7 mm. The summary's
    tracking metrics equal an independent evaluation from the logged Θ."""
    from pathlib import Path

    from cdtsqp.analysis.plots import plot_tracking
    from cdtsqp.run.runner import run
    from cdtsqp.run.tracking import path_errors
    from cdtsqp.scenario.scenario import load_scenario

    s = load_scenario(Path(__file__).resolve().parents[1] / "tasks" / "panda_circle.yaml")
    with_ff, without = run(s, "qp-sri"), run(s, "qp-sri-noff")
    m = with_ff.summary.tracking["box_circle"]
    assert m["position_rms"] < 1e-3 and m["settle"] == 1.0
    assert with_ff.summary.position_violations_total == 0 and with_ff.summary.velocity_violations_total == 0
    lag = without.summary.tracking["box_circle"]["position_rms"]
    assert 0.9 < lag / (2 * math.pi * 0.05 / 2.0 / 10.0) < 1.1
    log, ref = with_ff.log, s.tasks[1].trajectory
    keep = log.t >= 1.0
    d = [np.linalg.norm(dq.translation(cdts(arm_poses(s.robot, q)).x_a) - ref.position(t)[0])
         for q, t in zip(log.q[keep], log.t[keep])]
    assert abs(np.sqrt(np.mean(np.square(d))) - m["position_rms"]) < 1e-9
    assert abs(max(d) - m["position_max"]) < 1e-9
    # the recorded reference path (what the recording draws and compare plots) gives the same errors
    t_path, e_path = path_errors(log)["box_circle"]
    np.testing.assert_allclose(e_path[t_path >= 1.0], d, rtol=0, atol=1e-12)
    png = plot_tracking([with_ff.log, without.log], tmp_path / "tracking.png")
    assert png.stat().st_size > 10_000


def test_a_moving_secondary_task_gets_its_feedforward_on_the_split_level():
    """A moving task at priority 2 (the kernel splits that level for law (8) and the QP's lower
    level): its e is e + f/K, as on the Python path, and ‖e‖ stays the error's own norm."""
    robot = load_robot("panda_dual")
    rng = np.random.default_rng(4)
    for _ in range(5):
        theta = start(robot, rng)
        ref = moving_path(rng, robot, theta, "waypoints", offset=0.01)
        grasp, box = tasks_for(robot, theta, ref)
        box.priority = 2
        step = ControlStep(robot, [grasp, box], ClosedFormConfig(inversion="dls"), DT)
        for t in rng.uniform(0.0, 1.0, 3):
            step.time = t
            c = step.tracker.track(robot, theta)
            problem, err = step.problem(c, theta)
            terms, perr = step._moving.terms(step.tasks, c, theta, t)
            np.testing.assert_allclose(problem.levels[1][0].e, terms[1].e, rtol=0, atol=1e-12)
            np.testing.assert_allclose(err, perr, rtol=0, atol=1e-12)
            moving = np.abs(ref.at(t)[1]).max() > 1e-6
            assert (abs(np.linalg.norm(terms[1].e) - err[1]) > 1e-9) == moving  # f/K added only while moving


def test_bench_times_the_trajectory_target_against_the_constant_one():
    from cdtsqp.analysis.bench_moving import moving_tasks, time_moving_target
    from cdtsqp.data import TASKS_DIR
    from cdtsqp.scenario.scenario import load_scenario

    s = load_scenario(TASKS_DIR / "nao_tray.yaml")
    moved = moving_tasks(list(s.tasks))
    assert [t.trajectory is not None for t in moved] == [True, False, False]
    r = time_moving_target(s, "cf-sri", 40, 5)
    assert r["constant"]["median"] > 0 and r["moving"]["median"] > 0 and np.isfinite(r["ratio"])


def test_the_service_takes_a_feedforward_and_a_trajectory_that_starts_when_set():
    """Protocol version 2: set_targets with a ``rate`` (the feed-forward of a streamed target)
    or with waypoints (time 0 = the next tick); a rate of the wrong length is BAD_TARGET."""
    from pathlib import Path

    from cdtsqp.data import TASKS_DIR
    from cdtsqp.scenario.scenario import load_scenario
    from cdtsqp.service.protocol import PROTOCOL_VERSION, SUPPORTED_VERSIONS, Status, Tick
    from cdtsqp.service.session import Refused, Session

    assert PROTOCOL_VERSION == 2 and SUPPORTED_VERSIONS == (1, 2)
    s = load_scenario(TASKS_DIR / "panda_box.yaml")
    sess = Session("ff", s, "cf-dls", Path("unused.rrd"), 10**6, 0.0)
    q = s.theta0.copy()
    for k in range(3):
        q = q + s.dt * np.array(sess.tick(Tick(type="tick", session="ff", seq=k, t=k * s.dt, q=list(q)), 0.0)["qdot"])
    box = sess.step.tasks[1]
    rate = [0.0] * 4 + [0.0, 0.01, 0.0, 0.0]
    sess.set_targets({"box_pose": Target(quaternion=list(box.target[:4]), position=list(dq.translation(box.target)),
                                         rate=rate)}, 0.0)
    c = sess.step.tracker.track(s.robot, q)
    e_on = sess.step.problem(c, q)[0].levels[0][0].e
    moved = sess.step.tasks[1]
    expected = moved.feedforward_term(c, q, np.array(rate))
    assert np.abs(expected).max() > 1e-3
    e_off = moved.with_coefficients(moved.target).terms(c, q)
    np.testing.assert_allclose(e_on[8:16], e_off.gain * e_off.e + expected, atol=1e-12)
    with pytest.raises(Refused) as exc:
        sess.set_targets({"box_pose": Target(quaternion=[1, 0, 0, 0], position=[0.3, 0, 0.3], rate=[0.0] * 4)}, 0.0)
    assert exc.value.status == Status.BAD_TARGET and "rate" in str(exc.value)
    with pytest.raises(Refused) as exc:
        sess.set_targets({"box_pose": Target(relative=True, samples="/etc/passwd")}, 0.0)
    assert exc.value.status == Status.BAD_TARGET and "samples" in str(exc.value)
    now = sess.step.time
    sess.set_targets({"box_pose": Target(relative=True, waypoints=[
        {"t": 0.0, "position": [0, 0, 0], "rpy": [0, 0, 0]}, {"t": 1.0, "position": [0, 0, 0.05], "rpy": [0, 0, 0]}])},
        0.0)
    ref = sess.step.tasks[1].trajectory
    np.testing.assert_allclose(ref.at(now)[0], ref.ref.at(0.0)[0])  # starts at the next tick
    assert not ref.at(now)[1].any() and ref.at(now + 0.5)[1].any()





def test_a_new_target_keeps_the_tasks_feedforward_switch():
    """A target given in the spec's format (the service's full path, ``retargeted``) rebuilds the
    task from the spec's format; a task whose spec said ``feedforward: false`` must stay so, as
    ``with_coefficients`` (the short path) keeps it."""
    from cdtsqp.data import TASKS_DIR
    from cdtsqp.scenario.retarget import retargeted
    from cdtsqp.scenario.scenario import load_scenario

    s = load_scenario(TASKS_DIR / "panda_box.yaml")
    box = next(t for t in s.tasks if t.name == "box_pose")
    start = lambda: cdts(arm_poses(s.robot, s.theta0))  # noqa: E731
    target = Target(quaternion=list(box.target[:4]), position=list(dq.translation(box.target) + [0.0, 0.01, 0.0]))
    for switch in (False, True):
        box.feedforward = switch
        moved = retargeted(s.tasks, {"box_pose": target}, s, start)
        new = next(t for t in moved if t.name == "box_pose")
        assert new is not box and new.feedforward is switch
        assert box.with_coefficients(new.target).feedforward is switch
