"""Simulators: exact kinematic integration with rigid stops; MuJoCo servos, soft stops, noise,
disturbances, timestep checks and offscreen rendering (on the shipped NAO model)."""

import ctypes.util
from types import SimpleNamespace

import numpy as np
import pytest

from cdtsqp.errors import InputError, NumericalError, SpecError
from cdtsqp.robot.model import load_robot
from cdtsqp.sim import (
    KinematicSim,
    Simulator,
    integrate_with_stops,
    make_simulator,
    parse_sim_config,
)
from cdtsqp.sim.mujoco_sim import MujocoSim
from cdtsqp.sim.render import RenderError, render_frames

DT = 0.005  # [s]


def box_robot(n=3):
    """Only what the kinematic simulator reads: n and the ranges [rad]."""
    return SimpleNamespace(n=n, q_min=np.full(n, -1.0), q_max=np.full(n, 1.0))


@pytest.fixture(scope="module")
def nao():
    return load_robot("nao_h25")


def run(sim, qdot, ticks, dt=DT):
    return np.array([sim.step(qdot, dt) for _ in range(ticks)])


# ------------------------------------------------------------------ kinematic


def test_kinematic_integration_is_exact():
    rng = np.random.default_rng(0)
    sim = make_simulator(box_robot(), {"type": "kinematic"})
    assert isinstance(sim, Simulator) and isinstance(sim, KinematicSim)
    q0 = np.array([0.1, -0.2, 0.3])
    q = sim.reset(q0)
    qdots = rng.uniform(-0.5, 0.5, (50, 3))
    expected = q0.copy()
    for qdot in qdots:
        q = sim.step(qdot, 0.01)
        expected = expected + qdot * 0.01
    np.testing.assert_allclose(q, expected, rtol=0, atol=1e-15)
    assert sim.time == pytest.approx(0.5) and sim.stop_events == 0 and not sim.at_stop.any()


def test_kinematic_stop_counts_arrival_once_and_releases():
    sim = KinematicSim(box_robot())
    sim.reset(np.array([0.9, 0.0, 0.0]))
    qs = run(sim, np.array([1.0, 0.0, 0.0]), 40, dt=0.01)  # reaches 1.0 after 10 ticks
    assert np.all(qs[:, 0] <= 1.0) and qs[-1, 0] == 1.0  # stays exactly at the stop
    assert sim.at_stop.tolist() == [True, False, False]
    assert sim.stop_events == 1  # counted on arrival, not on every tick at the stop
    q = sim.step(np.array([-1.0, 0.0, 0.0]), 0.01)  # commanded inward: leaves the stop
    assert q[0] == pytest.approx(0.99) and not sim.at_stop.any()
    run(sim, np.array([1.0, 0.0, 0.0]), 5, dt=0.01)  # back at it: a second arrival
    assert sim.stop_events == 2
    sim.reset(np.zeros(3))
    assert sim.stop_events == 0 and not sim.at_stop.any() and sim.time == 0.0


def test_kinematic_start_outside_moves_inward_only():
    sim = KinematicSim(box_robot())
    q0 = np.array([1.5, -1.5, 0.0])  # joints 0 and 1 start outside [-1, 1]
    sim.reset(q0)
    q = sim.step(np.array([1.0, -1.0, 0.0]), 0.1)  # further out: blocked, stays where it is
    np.testing.assert_array_equal(q, q0)
    assert sim.at_stop.tolist() == [True, True, False] and sim.stop_events == 2
    q = sim.step(np.array([-1.0, 1.0, 0.0]), 0.1)  # toward the range: free, even while outside
    np.testing.assert_allclose(q, [1.4, -1.4, 0.0], atol=1e-15)
    assert not sim.at_stop.any()
    step = integrate_with_stops(np.array([1.5]), np.array([-30.0]), 0.1, np.array([-1.0]), np.array([1.0]))
    assert step.q[0] == -1.0 and step.blocked[0]  # crossing the whole range ends at the far stop


def test_kinematic_nan_raises_and_does_not_integrate():
    sim = KinematicSim(box_robot())
    sim.reset(np.zeros(3))
    sim.step(np.full(3, 0.1), 0.1)
    with pytest.raises(NumericalError, match="tick 1"):
        sim.step(np.array([0.0, np.nan, 0.0]), 0.1)
    with pytest.raises(NumericalError):
        sim.step(np.array([np.inf, 0.0, 0.0]), 0.1)
    np.testing.assert_allclose(sim.step(np.zeros(3), 0.1), np.full(3, 0.01))  # state untouched
    with pytest.raises(InputError, match="qdot"):
        sim.step(np.zeros(4), 0.1)
    with pytest.raises(InputError, match="dt"):
        sim.step(np.zeros(3), 0.0)


def test_sim_config_errors_name_the_field():
    with pytest.raises(SpecError, match=r"task\.yaml.*'simulator'.*kinematic or type: mujoco"):
        parse_sim_config({"type": "bullet"}, "task.yaml")
    with pytest.raises(SpecError, match=r"simulator\.noise\.std"):
        parse_sim_config({"type": "mujoco", "noise": {"std": -1}}, "task.yaml")
    with pytest.raises(SpecError, match=r"simulator\.disturbance\.push\.duration"):
        parse_sim_config({"type": "mujoco", "disturbance": {"push": {"body": "x", "force": [1, 0, 0]}}})
    cfg = parse_sim_config({"type": "mujoco", "timestep": "model", "render": {"every": 5}})
    assert cfg.timestep == "model" and cfg.render.every == 5 and cfg.render.width == 640


# ------------------------------------------------------------------ MuJoCo (NAO)


def test_mujoco_tracks_a_ramp_up_to_gravity_sag(nao):
    sim = make_simulator(nao, {"type": "mujoco"})
    assert sim.name == "mujoco" and isinstance(sim, Simulator)
    sim.reset(nao.q_home)
    qdot = np.zeros(nao.n)
    qdot[[0, 3, 5, 8]] = [0.3, 0.3, -0.3, -0.3]  # shoulder pitches and elbow rolls, inside the range
    q = run(sim, qdot, 200)[-1]  # 1 s
    np.testing.assert_allclose(sim.q_cmd, nao.q_home + qdot * 1.0, atol=1e-12)  # integrated command
    ramp_err = q - sim.q_cmd
    q_hold = run(sim, np.zeros(nao.n), 200)[-1]  # then hold: the static gravity sag there
    sag = q_hold - sim.q_cmd
    print(f"gravity sag [rad] {np.round(sag, 4)}; ramp minus sag {np.round(ramp_err - sag, 4)}")
    assert np.abs(sag).max() < 0.06  # the descriptor's kp keeps the sag near 0.05 rad
    assert np.abs(sag).max() > 1e-3  # measured, not the command: gravity is on
    assert np.abs(ramp_err - sag).max() < 0.01  # velocity feed-forward: no kv·q̇/kp lag on top


def test_mujoco_stop_holds_near_limit_and_counts_once(nao):
    sim = make_simulator(nao, {"type": "mujoco"})
    j = nao.joint_names.index("LElbowRoll")  # home -1.0, stop at -0.0349
    qdot = np.zeros(nao.n)
    qdot[j] = 1.5
    sim.reset(nao.q_home)
    qs = run(sim, qdot, 300)  # arrives after ~0.64 s, then pushes for ~0.86 s
    penetration = (qs[:, j] - nao.q_max[j]).max()
    print(f"LElbowRoll peak penetration past its stop: {penetration:.2e} rad")
    assert penetration < 0.01 and abs(qs[-1, j] - nao.q_max[j]) < sim.config.stop_tol
    assert sim.at_stop[j] and sim.at_stop.sum() == 1 and sim.stop_events == 1
    run(sim, -qdot, 20)
    assert not sim.at_stop.any() and sim.stop_events == 1


def test_mujoco_velocity_actuation_into_a_stop(nao):
    kv = {name: (0.05 if "Wrist" in name else 0.5) for name in nao.joint_names}  # [N·m·s/rad]
    sim = make_simulator(nao, {"type": "mujoco", "actuation": {"type": "velocity", "kv": kv}})
    sim.reset(nao.q_home)
    qdot = np.zeros(nao.n)
    qdot[[2, 4]] = 2.0  # LElbowYaw (arrives after ~1.8 s), LWristYaw pushed into their upper stops
    qs = run(sim, qdot, 500)
    penetration = (qs[:, [2, 4]] - nao.q_max[[2, 4]]).max()
    print(f"velocity mode peak penetration: {penetration:.3f} rad")
    assert penetration < 0.03 and sim.at_stop[[2, 4]].all() and sim.stop_events == 2


def test_mujoco_noise_is_seeded(nao):
    def measurements(seed):
        sim = make_simulator(nao, {"type": "mujoco", "noise": {"std": 0.002}, "seed": seed})
        out = [sim.reset(nao.q_home)]
        out += [sim.step(np.zeros(nao.n), DT) - sim.data.qpos[sim._qadr] for _ in range(100)]
        return sim, np.array(out)

    sim, a = measurements(7)
    _, b = measurements(7)
    _, c = measurements(8)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.std(a[1:]) == pytest.approx(0.002, rel=0.15)  # noise = measured − true qpos
    sim.reset(nao.q_home)  # reset re-seeds: the same run again
    again = np.array([sim.step(np.zeros(nao.n), DT) - sim.data.qpos[sim._qadr] for _ in range(100)])
    np.testing.assert_array_equal(again, a[1:])


def test_mujoco_reset_restores_the_whole_state(nao):
    sim = make_simulator(nao, {"type": "mujoco"})
    qdot = np.linspace(-0.3, 0.3, nao.n)
    sim.reset(nao.q_home)
    first = run(sim, qdot, 50)
    cmd = sim.q_cmd.copy()
    sim.reset(nao.q_home)
    assert sim.time == 0.0 and np.array_equal(sim.q_cmd, nao.q_home)
    np.testing.assert_array_equal(run(sim, qdot, 50), first)
    np.testing.assert_array_equal(sim.q_cmd, cmd)


def test_mujoco_payload_stays_welded_and_finite(nao):
    sim = make_simulator(nao, {"type": "mujoco", "disturbance": {"payload": {"mass": 0.2}}})
    q0 = sim.reset(nao.q_home)
    m, d = sim.model, sim.data
    hands = [m.site(s).id for s in nao.ee_frames]
    grips = [m.site(f"cdtsqp_tray_grip{k}").id for k in (1, 2)]
    qs = run(sim, np.zeros(nao.n), 2000)  # 10 s
    assert np.all(np.isfinite(qs)) and np.all(np.isfinite(d.qpos)) and np.abs(d.qvel).max() < 1e-2
    gap = max(np.linalg.norm(d.site_xpos[h] - d.site_xpos[g]) for h, g in zip(hands, grips))
    assert gap < 1e-3  # [m] the weld holds
    free = make_simulator(nao, {"type": "mujoco"})
    free.reset(nao.q_home)
    extra_sag = qs[-1] - run(free, np.zeros(nao.n), 2000)[-1]
    print(f"extra sag from a 0.2 kg tray [rad]: {np.round(extra_sag, 4)}")
    assert 1e-3 < np.abs(extra_sag).max() < 0.1 and np.abs(qs[-1] - q0).max() < 0.2


def test_mujoco_push_deflects_during_its_window(nao):
    push = {"body": "l_wrist", "force": [0.0, 0.0, -3.0], "start": 0.5, "duration": 0.5}
    sim = make_simulator(nao, {"type": "mujoco", "disturbance": {"push": push}})
    sim.reset(nao.q_home)
    qs = run(sim, np.zeros(nao.n), 400)  # 2 s
    before, during, after = qs[99], qs[199], qs[-1]  # t = 0.5, 1.0, 2.0 s
    assert np.abs(during - before)[:5].max() > 0.05  # the left arm gives way
    assert np.abs(during - before)[5:].max() < 1e-3  # the right arm does not feel it
    assert np.abs(after - before).max() < 0.01  # and recovers once the push ends
    with pytest.raises(SpecError, match=r"push\.body.*l_wrist"):
        make_simulator(nao, {"type": "mujoco", "disturbance": {"push": {**push, "body": "nose"}}})


def test_mujoco_dt_must_be_a_multiple_of_the_timestep(nao):
    sim = make_simulator(nao, {"type": "mujoco", "timestep": "model"}, source="task.yaml")
    assert sim.timestep == pytest.approx(0.002)  # the MJCF's <option timestep>
    sim.reset(nao.q_home)
    with pytest.raises(InputError, match=r"task\.yaml.*'dt'.*multiple of the MuJoCo timestep 0\.002"):
        sim.step(np.zeros(nao.n), 0.005)
    sim.step(np.zeros(nao.n), 0.004)
    sim.step(np.zeros(nao.n), 0.004 + 1e-12)  # within 1e-9: accepted
    assert sim.time == pytest.approx(0.008)
    with pytest.raises(NumericalError):
        sim.step(np.full(nao.n, np.nan), 0.004)


def test_mujoco_needs_gains(nao):
    import dataclasses

    bare = dataclasses.replace(nao, actuation=None)
    with pytest.raises(SpecError, match=r"simulator\.actuation\.kp"):
        MujocoSim(bare, parse_sim_config({"type": "mujoco"}))
    sim = MujocoSim(bare, parse_sim_config({"type": "mujoco", "actuation": {"kp": 8.0}}))
    assert np.all(sim.kv > 0)  # kv unset: critically damped by MuJoCo's dampratio


def test_render_frames_and_the_missing_gl_message(nao, tmp_path):
    sim = make_simulator(nao, {"type": "mujoco", "render": {"width": 64, "height": 48, "every": 10}})
    sim.reset(nao.q_home)
    run(sim, np.full(nao.n, 0.2), 20)
    assert len(sim.frames) == 3  # ticks 0, 10, 20
    try:
        result = sim.render_frames(tmp_path / "frames")
    except RenderError as err:  # no GL on this machine: the clear message, never a crash
        assert "apt-get install" in str(err)
    else:
        from PIL import Image

        assert len(result.paths) == 3 and result.backend in ("egl", "osmesa")
        assert Image.open(result.paths[0]).size == (64, 48)
    if ctypes.util.find_library("OSMesa") is None:  # a backend whose libraries are missing here
        with pytest.raises(RenderError, match=r"osmesa.*libosmesa6"):
            render_frames(sim.model, sim.frames, tmp_path / "none", 64, 48, backends=("osmesa",))
    with pytest.raises(RenderError, match="backends"):
        render_frames(sim.model, sim.frames, tmp_path / "none", backends=("glx",))


def test_mujoco_world_matches_pinocchio_with_a_moved_base(nao):
    import pinocchio as pin

    moved = nao.with_base(pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.7), np.array([0.3, -0.1, 0.5])))
    sim = make_simulator(moved, {"type": "mujoco"})
    theta = np.random.default_rng(1).uniform(nao.q_min, nao.q_max)
    sim.reset(theta)
    for frame, placement in zip(moved.ee_frames, moved.ee_placements(theta)):
        site = sim.model.site(frame).id
        np.testing.assert_allclose(sim.data.site_xpos[site], placement.translation, atol=1e-12)
        np.testing.assert_allclose(sim.data.site_xmat[site].reshape(3, 3), placement.rotation, atol=1e-12)
