"""Trajectory references (docs/design.md §4.1): analytic rates ≡ central differences, ScLERP
endpoints and midpoints exact, specs and CSV samples refused with file, row and field named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cdtsqp import dq
from cdtsqp.errors import InputError, SpecError
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.tasks.trajectory import Circle, Waypoints, interpolate, timing

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def unit_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


GEN = {"pose": lambda rng: dq.from_rt(unit_quat(rng), rng.uniform(-1, 1, 3)),
       "orientation": unit_quat,
       "translation": lambda rng: np.r_[0.0, rng.uniform(-1, 1, 3)],
       "distance": lambda rng: np.array([rng.uniform(0.1, 1.0) ** 2])}


@pytest.mark.parametrize("kind", list(GEN))
@pytest.mark.parametrize("how", ["quintic", "linear"])
def test_rates_equal_central_differences(kind, how):
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(10):
        times = np.cumsum(np.r_[rng.uniform(0, 0.5), rng.uniform(0.2, 1.0, 3)])
        ref = Waypoints(kind, times, np.array([GEN[kind](rng) for _ in times]), how)
        for t in rng.uniform(0, times[-1] + 0.5, 20):
            d = 1e-6
            fd = (ref.at(t + d)[0] - ref.at(t - d)[0]) / (2 * d)
            worst = max(worst, np.abs(fd - ref.at(t)[1]).max())
    assert worst < 1e-6


def test_circle_rate_and_geometry():
    rng = np.random.default_rng(1)
    for _ in range(20):
        x0 = GEN["pose"](rng)
        c = Circle("pose", x0, rng.uniform(0.01, 0.2), rng.uniform(0.5, 5), rng.normal(size=3))
        np.testing.assert_allclose(c.at(0.0)[0], x0, atol=1e-12)  # starts at the start
        for t in rng.uniform(0, 10, 10):
            h, hd = c.at(t)
            d = 1e-6
            np.testing.assert_allclose((c.at(t + d)[0] - c.at(t - d)[0]) / (2 * d), hd, atol=1e-6)
            p = dq.translation(h)
            assert abs(np.linalg.norm(p - c.center) - c.radius) < 1e-12  # on the circle
            np.testing.assert_allclose(h[:4], x0[:4], atol=0)  # orientation held
        np.testing.assert_allclose(c.at(c.period)[0], x0, atol=1e-12)  # periodic


def test_sclerp_endpoints_and_midpoints_are_exact():
    """x0 (x0* x1)^s: x0 at s = 0, x1 at s = 1; at s = ½ the rotation is the SLERP midpoint
    (r0 + r1)/‖r0 + r1‖ and the translation (p0 + p1)/2 (the decoupled pow of §2); SLERP likewise."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        x0, x1 = GEN["pose"](rng), GEN["pose"](rng)
        x1 = -x1 if x0[:4] @ x1[:4] < 0 else x1
        step = dq.log(dq.mul(dq.conj(x0), x1))
        np.testing.assert_allclose(interpolate("pose", x0, step, 0.0, 0.0)[0], x0, atol=1e-15)
        np.testing.assert_allclose(interpolate("pose", x0, step, 1.0, 0.0)[0], x1, atol=1e-12)
        mid = interpolate("pose", x0, step, 0.5, 0.0)[0]
        np.testing.assert_allclose(mid, dq.mul(x0, dq.pow(dq.mul(dq.conj(x0), x1), 0.5)), atol=1e-12)
        r = (x0[:4] + x1[:4]) / np.linalg.norm(x0[:4] + x1[:4])
        np.testing.assert_allclose(mid[:4], r, atol=1e-12)
        np.testing.assert_allclose(dq.translation(mid), (dq.translation(x0) + dq.translation(x1)) / 2, atol=1e-12)
        r0, r1 = x0[:4], x1[:4]
        u = dq.qlog(dq.qmul(dq.qconj(r0), r1))
        np.testing.assert_allclose(interpolate("orientation", r0, u, 1.0, 0.0)[0], r1, atol=1e-12)
        np.testing.assert_allclose(interpolate("orientation", r0, u, 0.5, 0.0)[0], r, atol=1e-12)


def test_waypoints_hold_before_and_after_take_the_short_way_and_refuse_bad_times():
    rng = np.random.default_rng(3)
    a, b = GEN["orientation"](rng), GEN["orientation"](rng)
    ref = Waypoints("orientation", np.array([0.5, 1.5]), np.array([a, -b]))
    np.testing.assert_array_equal(ref.at(0.0)[0], a)
    np.testing.assert_array_equal(ref.at(0.0)[1], 0.0)
    assert np.allclose(ref.at(9.0)[0], b if a @ b >= 0 else -b) and not ref.at(9.0)[1].any()
    assert all(ref.at(t)[0] @ a > 0 for t in np.linspace(0.5, 1.0, 11))  # no detour through −a
    for s, ds in (timing("quintic", 0.0), timing("quintic", 1.0)):
        assert ds == 0.0  # at rest at every waypoint
    with pytest.raises(ValueError, match="waypoint 2"):
        Waypoints("translation", np.array([0.0, 1.0, 1.0]), np.zeros((3, 4)))


def spec_text(target: str, primitive: str = "absolute_pose") -> str:
    return f"""
robot: panda_dual
dt: 0.01
duration: 0.1
tasks:
  - name: box
    primitive: {primitive}
    target: {target}
    gain: 1.0
controllers:
  qp: {{type: qp}}
"""


@pytest.mark.parametrize("target, field, words", [
    ("{relative: true, waypoints: [{t: 0.0, position: [0, 0, 0], rpy: [0, 0, 0]}, "
     "{t: 0.0, position: [0, 0, 0.1], rpy: [0, 0, 0]}]}", "tasks[0].target.waypoints", "waypoints[1].t"),
    ("{waypoints: [{t: 0.0, position: [0, 0, 0], quaternion: [1, 0, 0, 0.5]}]}", "tasks[0].target.waypoints",
     "unit quaternion"),
    ("{waypoints: [{t: 0.0, position: [0, 0, 0]}]}", "tasks[0]", "waypoints[0]: absolute_pose needs an orientation"),
    ("{waypoints: [{t: 0.0, position: [0, 0, .nan], rpy: [0, 0, 0]}]}", "tasks[0].target", "waypoints[0].position[2]"),
    ("{waypoints: [{t: -1.0, position: [0, 0, 0], rpy: [0, 0, 0]}]}", "tasks[0].target.waypoints[0].t", ""),
    ("{circle: {radius: 0.05, period: 2.0}}", "tasks[0]", "relative: true"),
    ("{relative: true, circle: {radius: 0.05, period: 2.0, normal: [0, 0, 0]}}", "tasks[0].target.circle", "normal"),
    ("{relative: true, position: [0, 0, 0], rpy: [0, 0, 0], circle: {radius: 0.05, period: 2.0}}", "tasks[0]",
     "one of waypoints|samples|circle"),
])
def test_bad_trajectories_in_a_spec_name_the_field(tmp_path, target, field, words):
    path = tmp_path / "bad.yaml"
    path.write_text(spec_text(target))
    with pytest.raises(SpecError) as exc:
        load_scenario(path)
    msg = str(exc.value)
    assert str(path) in msg and field in msg and words in msg, msg


def test_a_circle_is_for_poses_and_translations_and_posture_takes_no_trajectory(tmp_path):
    for prim, words in (("absolute_orientation", "a circle is for a pose or a translation"),
                        ("posture", "posture needs")):
        path = tmp_path / f"{prim}.yaml"
        path.write_text(spec_text("{relative: true, circle: {radius: 0.05, period: 2.0}}", prim))
        with pytest.raises(SpecError, match=words):
            load_scenario(path)


def test_samples_file_equals_waypoints_and_bad_rows_are_refused(tmp_path):
    rows = [(0.0, 0.0, 0.0, 0.0), (0.5, 0.02, 0.0, 0.01), (1.0, 0.02, 0.03, 0.0)]
    (tmp_path / "path.csv").write_text("t,x,y,z\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    wp = ", ".join(f"{{t: {r[0]}, position: [{r[1]}, {r[2]}, {r[3]}]}}" for r in rows)
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text(spec_text("{relative: true, samples: path.csv}", "absolute_translation"))
    b.write_text(spec_text(f"{{relative: true, waypoints: [{wp}]}}", "absolute_translation"))
    ra, rb = load_scenario(a).tasks[0].trajectory, load_scenario(b).tasks[0].trajectory
    for t in np.linspace(-0.1, 1.2, 27):
        np.testing.assert_array_equal(ra.at(t)[0], rb.at(t)[0])
        np.testing.assert_array_equal(ra.at(t)[1], rb.at(t)[1])
    bad = {"0,0,0,0\n1,0,0\n": "row 2", "0,0,0,0\n1,0,x,0\n": "row 2", "0,0,0,0\n0,0,0,0\n": "row 2, column t",
           "0,0,0,nan\n": "row 1, column z", "0,0,0,11\n": "row 1", "t,x,y,z\n": "at least one sample"}
    for text, where in bad.items():
        (tmp_path / "path.csv").write_text(text)
        with pytest.raises(InputError) as exc:
            load_scenario(a)
        assert "path.csv" in str(exc.value) and where in str(exc.value), str(exc.value)
    (tmp_path / "path.csv").write_text("0,1,0,0,0.5,0,0,0\n")
    a.write_text(spec_text("{samples: path.csv}", "absolute_pose"))
    with pytest.raises(InputError, match="row 1, columns w..z"):
        load_scenario(a)
    (tmp_path / "path.csv").unlink()
    with pytest.raises(InputError, match="readable CSV"):
        load_scenario(a)


@pytest.mark.parametrize("name", ["panda_circle", "nao_tray_path"])
def test_shipped_trajectory_specs_load_with_a_moving_target(name):
    s = load_scenario(TASKS / f"{name}.yaml")
    moving = [t for t in s.tasks if t.trajectory is not None]
    assert moving and any(c.feedforward for c in s.spec.controllers.values()) \
        and any(not c.feedforward for c in s.spec.controllers.values())


def test_the_packed_compiled_reference_equals_the_numpy_one():
    """tasks/trajectory_kernel.py (what the level kernel evaluates each tick) ≡ ref.at(t), and
    its invariant maps ≡ H⁻(h) C."""
    from cdtsqp.tasks.kernel import _invariant_map
    from cdtsqp.tasks.trajectory import Held, Shifted
    from cdtsqp.tasks.trajectory_kernel import evaluate, invariant_map_into, pack

    rng = np.random.default_rng(5)
    refs = [Waypoints(kind, np.array([0.0, 0.5, 1.2, 2.0]), np.array([GEN[kind](rng) for _ in range(4)]), how)
            for kind in GEN for how in ("quintic", "linear")]
    refs += [Waypoints("pose", np.array([0.3]), GEN["pose"](rng)[None]),
             Circle("pose", GEN["pose"](rng), 0.05, 2.0, rng.normal(size=3)),
             Circle("translation", GEN["translation"](rng), 0.05, 3.0), Held("pose", GEN["pose"](rng), rng.normal(size=8))]
    refs.append(Shifted(Shifted(refs[0], 0.3), 0.2))
    h, hd = np.zeros(8), np.zeros(8)
    for ref in refs:
        row = pack(ref, True)
        for t in rng.uniform(-0.5, 3.0, 40):
            evaluate(t, row, h, hd)
            a, b = ref.at(t)
            np.testing.assert_allclose(h[:a.size], a, rtol=0, atol=1e-14)
            np.testing.assert_allclose(hd[:b.size], b, rtol=0, atol=1e-13)
    M = np.zeros((2, 8, 8))
    for _ in range(20):
        x, q = GEN["pose"](rng), GEN["orientation"](rng)
        invariant_map_into(x, M, 1, 8)
        invariant_map_into(q, M, 0, 4)
        np.testing.assert_array_equal(M[1], _invariant_map(x))
        np.testing.assert_array_equal(M[0, :4, :4], _invariant_map(q))


def test_a_rate_is_refused_in_a_spec_and_on_a_joint_task(tmp_path):
    path = tmp_path / "r.yaml"
    path.write_text(spec_text("{position: [0.3, 0, 0.3], rpy: [0, 0, 0], rate: [0, 0, 0, 0, 0, 0, 0, 0]}"))
    with pytest.raises(SpecError, match="service's feed-forward"):
        load_scenario(path)
    path.write_text(spec_text("{joints: home, rate: [0.1]}", "posture"))
    with pytest.raises(SpecError, match="posture needs"):
        load_scenario(path)
