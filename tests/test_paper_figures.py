"""The paper-style figures: min/max decimation keeps bursts, the u_min component is the right number,
the figure has one legend and exists as PNG, SVG and PDF."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from cdtsqp.analysis.decimate import POINTS, decimate, minmax_indices
from cdtsqp.analysis.paper_figures import FORMATS, default_pairs, draw, paper_figure, umin_component
from cdtsqp.analysis.plots import plt
from cdtsqp.analysis.reproduce import PAPER_DIR
from cdtsqp.cdts.space import cdts
from cdtsqp.recording.bundle import read_bundle, write_bundle
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.run.runner import run
from cdtsqp.scenario.scenario import load_scenario

# ------------------------------------------------------------------------------ decimation


def test_decimation_keeps_a_one_tick_burst_and_the_envelope():
    rng = np.random.default_rng(0)
    T = 3000
    y = 1e-3 * np.exp(-np.linspace(0, 6, T)) + 1e-6 * rng.standard_normal(T)
    y[1234] = 5.0  # a one-tick velocity burst
    y[2222] = -3.0  # and a one-tick dip
    y[2000:2600] *= np.where(np.arange(600) % 2, 1.0, -1.0)  # chattering: sign flips every tick
    idx = minmax_indices(y)
    assert idx.size <= POINTS and np.all(np.diff(idx) > 0)
    assert 1234 in idx and 2222 in idx and idx[0] == 0 and idx[-1] == T - 1
    for a, b in [(0, T), (2000, 2600), (500, 1500)]:  # the envelope of every stretch survives
        inside = idx[(idx >= a) & (idx < b)]
        assert y[inside].max() == y[a:b].max() and y[inside].min() == y[a:b].min()
    t, yd = decimate(np.arange(T) * 0.005, y)
    assert t.size == yd.size == idx.size and yd.max() == 5.0


def test_decimation_leaves_short_curves_and_gaps_alone():
    y = np.arange(10.0)
    assert np.array_equal(minmax_indices(y), np.arange(10))
    y = np.sin(0.01 * np.arange(5000))
    y[1000:1400] = np.nan  # a gap on a log axis (non-positive values) stays a gap
    idx = minmax_indices(y, 500)
    assert np.isnan(y[idx]).any() and np.isfinite(y[idx]).sum() > 400
    with pytest.raises(ValueError):
        minmax_indices(y, 2)


# ------------------------------------------------------------------------------ u_min component


@pytest.fixture(scope="module")
def fig2_runs(tmp_path_factory):
    """Fig. 2's spec, 0.3 s, under cf-dls and cf-sri; the logs read back from their recording."""
    tmp = tmp_path_factory.mktemp("paper_fig")
    d = yaml.safe_load((PAPER_DIR / "fig2_dls_vs_sri.yaml").read_text())
    d["duration"] = 0.3
    spec = tmp / "fig2.yaml"
    spec.write_text(yaml.safe_dump(d, sort_keys=False))
    s = load_scenario(spec)
    logs = [run(s, name).log for name in ("cf-dls", "cf-sri")]
    back = read_bundle(write_bundle(logs, tmp / "runs.rrd"))
    return s, {g.meta.controller: g for g in back}, tmp


def test_umin_component_matches_the_dls_law_on_the_recording(fig2_runs):
    """From the recording alone: along u_min the DLS law moves the error by σ²/(σ²+λ²)·K·(u_minᵀe), so
    |u_minᵀ N q̇| from the logged q̇ must equal σ²/(σ²+λ²)·K·|u_minᵀ e| from umin_component."""
    s, logs, _ = fig2_runs
    g = logs["cf-dls"]
    lam = s.spec.controllers["cf-dls"].lambda_  # [unit of N]
    assert g.meta.controller_config.get("lambda_", g.meta.controller_config.get("lambda")) == lam
    K = {t.gain for t in s.tasks if t.priority == 1}
    assert len(K) == 1
    K = K.pop()
    u = umin_component(s, g)
    assert u.t.size == g.ticks  # a short run: every tick
    np.testing.assert_allclose(u.sigma_min, g.sigma_min, rtol=1e-9)  # the controller's own σ_min
    main = [t for t in s.tasks if t.priority == 1]
    for k in range(0, g.ticks, 7):
        th = g.q[k]
        c = cdts(arm_poses(s.robot, th), g.x_r[k])
        N = np.vstack([t.terms(c, th).N for t in main])
        r = min(sum(t.dof for t in main), s.robot.n)
        U, S, _ = np.linalg.svd(N)
        moved = abs(U[:, r - 1] @ N @ g.qdot[k])
        sig = S[r - 1]
        assert moved == pytest.approx(sig**2 / (sig**2 + lam**2) * K * u.component[k], rel=1e-6, abs=1e-12), k
    assert u.component.max() > 1e-6  # there is something along u_min to compare


def test_paper_figure_one_legend_and_three_formats(fig2_runs):
    s, logs, tmp = fig2_runs
    runs = [logs["cf-dls"], logs["cf-sri"]]
    main = [t.name for t in s.tasks if t.priority == 1]
    assert default_pairs(["cf-dls", "cf-sri", "qp-sri"]) == [("qp-sri", "cf-sri"), ("cf-sri", "cf-dls")]
    umin = {g.meta.controller: umin_component(s, g) for g in runs}
    fig = draw(runs, title="t", main=main, umin=umin, mu=1e-2)
    try:
        assert len(fig.legends) == 1 and all(a.get_legend() is None for a in fig.axes)
        texts = [x.get_text() for x in fig.legends[0].get_texts()]
        assert texts[:2] == ["cf-dls", "cf-sri"]
        titles = [a.get_title() for a in fig.axes if a.get_visible()]
        assert "difference: main error, cf-sri − cf-dls" in titles and any("u_min" in x for x in titles)
    finally:
        plt.close(fig)
    files = paper_figure(runs, tmp / "paper", title="t", main=main, umin=umin, mu=1e-2)
    assert set(files) == set(FORMATS)
    assert files["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in files["svg"].read_bytes()[:400]
    assert files["pdf"].read_bytes()[:5] == b"%PDF-"
