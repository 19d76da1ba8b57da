"""The view a reviewer opens (recording/view.py, events.py): read back from the .rrd, the seconds
timeline, the blueprint's legends, time panel and joint titles, the payload box, and the events."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from cdtsqp.recording import layout as L
from cdtsqp.recording.reader import read_recording
from cdtsqp.recording.recorder import _pose, write_recording
from runlog_factory import make_log, make_meta

NAO = ("LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw",
       "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw")
TRAY = [0.06, 0.12, 0.005]  # [m] half sizes


def _columns(store, entity: str, index: str = L.TICK) -> dict:
    tbl = store.reader(index=index, contents=entity).to_arrow_table().sort_by(index)
    return {name.split(":", 1)[-1] if name.startswith(entity) else name: tbl[name].to_pylist()
            for name in tbl.column_names}


def _blueprint(path: Path) -> dict[str, dict]:
    """Blueprint entity path -> {component: first value} (views, their legends, the time panel)."""
    rd = rr.chunk.RrdReader(path)
    out: dict[str, dict] = {}
    for c in rd.stream(store=rd.blueprints()[0]).collect().stream().to_chunks():
        b = c.to_record_batch()
        for name in b.schema.names:
            if ":" in name:
                v = b.column(name).to_pylist()[-1]
                key = name.split(":", 1)[1]
                keep = key == "visible_series"  # a list per view
                out.setdefault(c.entity_path, {})[key] = v[0] if isinstance(v, list) and v and not keep else v
    return out


def _texts(store, entity: str) -> list[tuple[int, float, str, str]]:
    """(tick, sim_time [s], text, level) of every TextLog row of ``entity``, in logging order."""
    rows = []
    for c in store.stream().to_chunks():
        if c.entity_path == entity:
            b = c.to_record_batch()
            sim = [x.total_seconds() if hasattr(x, "total_seconds") else x / 1e9 for x in b.column(L.SIM_TIME).to_pylist()]
            rows += list(zip(b.column(L.TICK).to_pylist(), sim, [t[0] for t in b.column("TextLog:text").to_pylist()],
                             [lv[0] for lv in b.column("TextLog:level").to_pylist()]))
    return rows


@pytest.fixture(scope="module")
def nao_log():
    meta = make_meta(n=10, k=2, joint_names=NAO, payload=TRAY, payload_grasp="carried",
                     v_max=np.full(10, 0.75),  # the factory's q̇ peaks at 0.8 rad/s: a velocity burst
                     constraints={"table": {"kind": "arm_scene", "unit": "m", "influence": 0.05}})
    log = make_log(T=400, meta=meta)
    margin = np.full(400, 0.02)  # [m]
    margin[250:262] = -0.003  # one violation of 12 ticks
    log._margin[:400, 0] = margin
    return log


@pytest.fixture(scope="module")
def rrd(nao_log, tmp_path_factory):
    return write_recording(nao_log, tmp_path_factory.mktemp("view") / "nao.rrd")


def test_every_plot_has_a_seconds_timeline_beside_the_tick(nao_log, rrd):
    store = rr.chunk.RrdReader(rrd).stream().collect()
    for entity in (L.PLOT_TASKS, L.PLOT_SIGMA, L.plot_q("LShoulderPitch"), L.PAYLOAD):
        cols = _columns(store, entity)
        np.testing.assert_array_equal(cols[L.TICK], np.arange(400))
        sim = np.array([x.total_seconds() if hasattr(x, "total_seconds") else x / 1e9 for x in cols[L.SIM_TIME]])
        np.testing.assert_allclose(sim, nao_log.t, atol=1e-6)  # [s]
    bp = _blueprint(rrd)
    assert bp["/time_panel"]["timeline"] == L.SIM_TIME  # the viewer opens on seconds


def test_joint_panels_have_short_titles_and_no_legend_legends_stay_in_a_corner(rrd):
    bp = _blueprint(rrd)
    views = {v["space_origin"]: (p, v["display_name"]) for p, v in bp.items() if "space_origin" in v}
    short = ["LShPitch", "LShRoll", "LElbowYaw", "LElbowRoll", "LWristYaw",
             "RShPitch", "RShRoll", "RElbowYaw", "RElbowRoll", "RWristYaw"]
    for joint, title in zip(NAO, short):
        path, name = views[L.plot_q(joint)]
        assert name == title and len(name) <= L.SHORT
        assert bp[f"{path}/PlotLegend"]["visible"] is False  # the title names the joint
    for origin in (L.PLOT_TASKS, L.PLOT_QDOT):
        path, _ = views[origin]
        assert "corner" in bp[f"{path}/PlotLegend"] and "visible" not in bp[f"{path}/PlotLegend"]
    path, name = views[L.PLOT_SIGMA]
    assert bp[f"{path}/PlotLegend"]["visible"] is False and "(blue)" in name and "(orange)" in name
    path, _ = views[L.WORLD]
    eye = bp[f"{path}/EyeControls3D"]
    assert 0.5 < np.linalg.norm(np.subtract(eye["position"], eye["look_target"])) < 1.5  # [m] NAO-sized


def test_the_carried_payload_is_a_box_of_its_real_size_at_the_absolute_pose(nao_log, rrd):
    store = rr.chunk.RrdReader(rrd).stream().collect()
    boxes = [c.to_record_batch() for c in store.stream().to_chunks() if c.entity_path == L.PAYLOAD]
    sizes = [b.column("Boxes3D:half_sizes").to_pylist() for b in boxes if "Boxes3D:half_sizes" in b.schema.names]
    assert len(sizes) == 1 and np.allclose(sizes[0][0][0], TRAY)
    cols = _columns(store, L.PAYLOAD)
    p = np.array([v[0] for v in cols["Transform3D:translation"]])
    pa, ra = _pose(nao_log.x_a)
    np.testing.assert_allclose(p, pa, atol=1e-6)  # [m] (float32) at x_a on every tick
    q = np.array([v[0] for v in cols["Transform3D:quaternion"]])  # x, y, z, w
    np.testing.assert_allclose(q[0], [0, 0, 0, 1], atol=1e-6)  # world-aligned at the start
    assert read_recording(rrd).meta.payload_grasp == "carried"


def test_the_events_panel_holds_stops_fallbacks_convergence_violations_and_anomalies(nao_log, rrd):
    store = rr.chunk.RrdReader(rrd).stream().collect()
    run_ev = _texts(store, L.LOG)
    assert [(r[0], r[2]) for r in run_ev] == [(e.tick, e.text) for e in nao_log.events]  # the stop, the fallback
    rows = _texts(store, L.LOG_ANALYSIS)
    for tick, sim, _, _ in run_ev + rows:
        assert sim == pytest.approx(nao_log.t[tick], abs=1e-6)  # [s] beside the tick
    for j, task in enumerate(nao_log.meta.task_names):  # each task: the start of its final stay within tolerance
        tol = nao_log.meta.tolerances[task]
        k = max(i for i in range(400) if nao_log.err[i, j] > tol) + 1
        hits = [r for r in rows if r[2].startswith(f"{task} converged")]
        assert [r[0] for r in hits] == [k] and hits[0][3] == "INFO"
        assert f"t = {nao_log.t[k]:.3f} s" in hits[0][2]
    viol = [r for r in rows if r[2].startswith("constraint table violated")]
    assert [(r[0], r[3]) for r in viol] == [(250, "WARN")] and "12 tick(s)" in viol[0][2] and "-0.003 m" in viol[0][2]
    burst = [r for r in rows if r[2].startswith("anomaly: velocity burst")]
    k, j = np.unravel_index(np.argmax(np.abs(nao_log.qdot)), nao_log.qdot.shape)
    assert [r[0] for r in burst] == [k] and NAO[j] in burst[0][2]
    assert read_recording(rrd).events == nao_log.events  # the derived events are not read back as the run's


def test_the_comparison_overlay_has_one_legend_and_one_colour_per_run(tmp_path):
    from cdtsqp.recording.bundle import OVERLAY, write_overlay

    logs = [make_log(T=20, meta=make_meta(controller=c)) for c in ("cf-dls", "cf-sri", "qp-sri")]
    path = write_overlay(logs, tmp_path / "o.rrd", "fig")
    store = rr.chunk.RrdReader(path).stream().collect()
    colours: dict[str, dict[str, int]] = {}
    for c in store.stream().to_chunks():
        b = c.to_record_batch()
        if "SeriesLines:colors" in b.schema.names:
            run = c.entity_path.rsplit("/", 1)[-1]
            colours.setdefault(run, {})[c.entity_path] = b.column("SeriesLines:colors").to_pylist()[0][0]
    assert set(colours) == {"cf-dls", "cf-sri", "qp-sri"}
    per_run = {run: set(v.values()) for run, v in colours.items()}
    assert all(len(v) == 1 and len(colours[r]) == 6 for r, v in per_run.items())  # 2 tasks + 4 panels
    assert len(set.union(*per_run.values())) == 3  # three runs, three colours
    bp = _blueprint(path)
    legends = [v for p, v in bp.items() if p.endswith("/PlotLegend")]
    assert sum("corner" in v for v in legends) == 1 and sum(v.get("visible") is False for v in legends) == 5
    assert bp["/time_panel"]["timeline"] == L.SIM_TIME
    assert OVERLAY == "/compare"


def test_legends_go_to_the_corner_the_curves_cross_least():
    from cdtsqp.recording.view import legend_corner

    t = np.linspace(0.0, 5.0, 500)[:, None]
    assert legend_corner(np.exp(-t)) == "RightTop"  # decayed: the top right is empty
    assert legend_corner(1.0 - np.exp(-t)) == "RightBottom"  # risen: the bottom right is empty
    assert legend_corner(np.hstack([np.exp(-t), -np.exp(-t)])) == "RightTop"  # q̇ → 0 from both sides: a tie
    assert legend_corner(np.exp(t - 5.0)) == "LeftTop"  # a growing error leaves the top left
    assert legend_corner(np.full((10, 2), np.nan)) == "RightTop"


def test_secondary_task_errors_get_their_own_view(tmp_path):
    meta = make_meta(n=4, k=2)
    meta.tolerances[meta.task_names[1]] = float("inf")  # a secondary task: not judged
    log = make_log(T=50, meta=meta)
    bp = _blueprint(write_recording(log, tmp_path / "s.rrd"))
    views = {p: v for p, v in bp.items() if v.get("space_origin") == L.PLOT_TASKS}
    assert sorted(v["display_name"] for v in views.values()) == ["main tasks: ‖e‖ and tolerances",
                                                                  "secondary tasks: ‖e‖"]
    masks = {}
    for p, v in views.items():
        masks[v["display_name"]] = next(c["visible_series"] for q, c in bp.items()
                                        if q.startswith(f"{p}/ViewContents/overrides") and "visible_series" in c)
    # the series of /plots/tasks: ‖e‖ of task 0, of task 1, then the tolerance of task 0, of task 1
    assert masks["main tasks: ‖e‖ and tolerances"] == [True, False, True, False]
    assert masks["secondary tasks: ‖e‖"] == [False, True, False, False]
