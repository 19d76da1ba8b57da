"""The bounded-IK reach check of a spec's main targets, and the spec's recorded `reach:` field."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from cdtsqp.errors import SpecError
from cdtsqp.scenario.reach import check_reach
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.scenario.spec import load_spec

START = {"LShoulderPitch": 0.6, "LShoulderRoll": 0.3, "LElbowRoll": -0.6,
         "RShoulderPitch": 1.0, "RShoulderRoll": -0.1, "RElbowRoll": 1.1}


def _spec(tmp_path, position, reach=None, name="r.yaml"):
    d = {"name": "r", "robot": "nao_h25", "dt": 0.005, "duration": 0.01, "initial": START,
         "tasks": [{"name": "p", "primitive": "absolute_translation", "gain": 0.4, "tolerance": 2e-3,
                    "target": {"position": position}},
                   {"name": "d", "primitive": "relative_distance", "gain": 0.4, "tolerance": 1e-3,
                    "target": {"distance": 0.2}}],
         "controllers": {"c": {"type": "closed_form"}}}
    if reach is not None:
        d["reach"] = reach
    p = tmp_path / name
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return p


def test_a_reachable_and_an_unreachable_target(tmp_path):
    ok = check_reach(load_scenario(_spec(tmp_path, [0.15, 0.0, 0.05])), starts=2)
    assert ok.reachable and ok.residual <= 1.0 and ok.sigma_min > 1e-3
    s = load_scenario(_spec(tmp_path, [0.15, 0.0, 0.05], name="s.yaml"))
    assert np.all(ok.theta >= s.robot.q_min) and np.all(ok.theta <= s.robot.q_max)
    far = check_reach(load_scenario(_spec(tmp_path, [1.0, 0.0, 0.0], name="f.yaml")), starts=2)
    assert not far.reachable and far.residual > 100  # 1 m in front of a NAO: out of reach
    assert far.as_spec()["reachable"] is False


def test_the_recorded_check_is_validated(tmp_path):
    good = {"residual": 0.1, "sigma_min": 0.02, "limit_margin": 0.3, "reachable": True}
    assert load_spec(_spec(tmp_path, [0.15, 0.0, 0.05], good)).reach.residual == 0.1
    with pytest.raises(SpecError, match="reach"):
        load_spec(_spec(tmp_path, [0.15, 0.0, 0.05], good | {"reachable": False}, "b.yaml"))
    with pytest.raises(SpecError, match="reach"):
        load_spec(_spec(tmp_path, [0.15, 0.0, 0.05], good | {"residual": "0.1"}, "c.yaml"))
