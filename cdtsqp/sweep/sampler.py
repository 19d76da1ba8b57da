"""The varied parameters of a sweep and one sample's values: drawn from a generator seeded by
(seed, sample index), so any sample is reproducible alone, on any engine (docs/design.md §7).

``Sampler(scenario, sweep)`` checks the ``sweep:`` block against the robot and the tasks (joint,
task, controller and parameter names; ranges that keep Θ inside the limits) and lists the
parameters in a fixed order; ``draw(seed, i)`` gives sample i's values and ``spec_for`` the
spec of that sample (the base spec with those values written in, validated again).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import ValidationError

from cdtsqp import dq
from cdtsqp.errors import SpecError
from cdtsqp.scenario.scenario import Scenario
from cdtsqp.scenario.spec import Spec
from cdtsqp.scenario.sweep_spec import Grid, Range, SweepSpec

SEED_MAX = 2**31  # simulator seeds are drawn in [0, SEED_MAX)


@dataclass(frozen=True)
class Param:
    """One varied parameter: a column of the results (``p.<name>``)."""

    name: str  # e.g. "initial.LShoulderPitch", "target.tray_pose.position[2]", "gain.tray_pose"
    kind: str  # "range" (uniform in [lo, hi]), "grid" (by sample index), "seed" (an integer)
    unit: str
    lo: float = 0.0
    hi: float = 0.0
    grid: tuple = ()


class Sampler:
    """The parameters ``sweep`` varies over ``scenario``; SpecError (naming ``source`` and the
    sweep field) for anything the scenario does not have."""

    def __init__(self, scenario: Scenario, sweep: SweepSpec, source: str):
        self.scenario, self.sweep, self.source = scenario, sweep, source
        self.params: list[Param] = []
        self._initial(sweep)
        self._targets(sweep)
        for task, v in sweep.gains.items():
            self._task(task, f"sweep.gains.{task}")
            if v.values()[0] <= 0:
                self._bad(f"sweep.gains.{task}", "gains K > 0 [1/s]", str(v.values()))
            self._add(f"gain.{task}", v, "1/s")
        self._controllers(sweep)
        mujoco = "mujoco" in (sweep.simulator or [scenario.spec.simulator.type])
        for field, v, unit in (("payload", sweep.payload, "kg"), ("noise", sweep.noise, "rad")):
            if v is not None:
                if not mujoco:
                    self._bad(f"sweep.{field}", "a MuJoCo simulator (the spec's, or mujoco in sweep.simulator)")
                if v.values()[0] < (1e-9 if field == "payload" else 0.0):
                    self._bad(f"sweep.{field}", f"values > 0 [{unit}]" if field == "payload" else "values ≥ 0 [rad]")
                self._add(field, v, unit)
        if sweep.noise_seed:
            if not mujoco:
                self._bad("sweep.noise_seed", "a MuJoCo simulator (the spec's, or mujoco in sweep.simulator)")
            self.params.append(Param("sim_seed", "seed", "1"))
        if sweep.simulator:
            self.params.append(Param("simulator", "grid", "", grid=tuple(sweep.simulator)))
        self.grid_size = math.prod(len(p.grid) for p in self.params if p.kind == "grid")

    # ------------------------------------------------------------------ checks, in sweep order

    def _bad(self, field: str, expected: str, got: str | None = None) -> None:
        raise SpecError(self.source, field, expected, got)

    def _add(self, name: str, v: Range | Grid, unit: str) -> None:
        if isinstance(v, Grid):
            self.params.append(Param(name, "grid", unit, grid=tuple(v.grid)))
        else:
            self.params.append(Param(name, "range", unit, v.lo, v.hi))

    def _task(self, name: str, field: str):
        task = next((t for t in self.scenario.spec.tasks if t.name == name), None)
        if task is None:
            self._bad(field, f"a task of the spec: {', '.join(t.name for t in self.scenario.spec.tasks)}", repr(name))
        return task

    def _initial(self, sweep: SweepSpec) -> None:
        init = sweep.initial
        if init is None:
            return
        r = self.scenario.robot
        names = init.joints if init.joints is not None else list(r.joint_names)
        for name in names:
            if name not in r.joint_names:
                self._bad("sweep.initial.joints", f"joints of {r.name}: {', '.join(r.joint_names)}", repr(name))
            j = r.joint_names.index(name)
            lo, hi = r.q_min[j] + init.margin, r.q_max[j] - init.margin
            if init.mode == "around":
                th = self.scenario.theta0[j]
                lo, hi = max(lo, th - init.radius), min(hi, th + init.radius)
            if lo > hi:
                self._bad("sweep.initial", f"a margin that leaves room inside the limits of {name} "
                                           f"[{r.q_min[j]:.6g}, {r.q_max[j]:.6g}] rad", f"margin {init.margin} rad")
            self.params.append(Param(f"initial.{name}", "range", "rad", float(lo), float(hi)))

    def _targets(self, sweep: SweepSpec) -> None:
        for name, off in sweep.targets.items():
            field = f"sweep.targets.{name}"
            target = self._task(name, field).target
            if target is None:
                self._bad(field, f"a task with a target ({name} has none)")
            if off.position is not None:
                if target.position is None:
                    self._bad(f"{field}.position", f"a task whose target has a position ({name})")
                for k, v in enumerate(off.position):
                    self._add(f"target.{name}.position[{k}]", v, "m")
            if off.rpy is not None:
                if target.quaternion is None and target.rpy is None:
                    self._bad(f"{field}.rpy", f"a task whose target has a rotation (quaternion or rpy) ({name})")
                for k, v in enumerate(off.rpy):
                    self._add(f"target.{name}.rpy[{k}]", v, "rad")
            if off.distance is not None:
                if target.distance is None:
                    self._bad(f"{field}.distance", f"a task whose target has a distance ({name})")
                if target.distance + off.distance.lo <= 0:
                    self._bad(f"{field}.distance", f"offsets that keep the distance > 0 (target {target.distance} m)",
                              str(off.distance.values()))
                self._add(f"target.{name}.distance", off.distance, "m")

    def _controllers(self, sweep: SweepSpec) -> None:
        ctrl = self.scenario.spec.controllers
        for name, params in sweep.controllers.items():
            if name not in ctrl:
                self._bad(f"sweep.controllers.{name}", f"a controller of the spec: {', '.join(ctrl)}", repr(name))
            fields = {(f.alias or k) for k, f in type(ctrl[name]).model_fields.items()}
            for p, v in params.items():
                if p not in fields or p == "type":
                    self._bad(f"sweep.controllers.{name}.{p}", f"a parameter of {name}: "
                                                               f"{', '.join(sorted(fields - {'type'}))}", repr(p))
                self._add(f"{name}.{p}", v, "")

    # ------------------------------------------------------------------ one sample

    def draw(self, seed: int, index: int) -> dict[str, Any]:
        """Sample ``index``'s values: ranges and seeds from its own generator
        (``SeedSequence(seed, spawn_key=(index,))``, as ``SeedSequence(seed).spawn`` gives),
        grids by index (mixed radix, the first grid fastest)."""
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))
        out: dict[str, Any] = {}
        rest = index
        for p in self.params:
            if p.kind == "range":
                out[p.name] = float(rng.uniform(p.lo, p.hi))
            elif p.kind == "seed":
                out[p.name] = int(rng.integers(0, SEED_MAX))
            else:
                rest, k = divmod(rest, len(p.grid))
                out[p.name] = p.grid[k]
        return out

    def spec_for(self, values: dict[str, Any]) -> Spec:
        """The base spec with ``values`` written in (ValueError if the result is no valid spec)."""
        s = self.scenario
        data = s.spec.model_dump(mode="json", by_alias=True)
        data["sweep"] = None
        theta = s.theta0.copy()
        for j, name in enumerate(s.robot.joint_names):
            theta[j] = values.get(f"initial.{name}", theta[j])
        data["initial"] = [float(x) for x in theta]
        tasks = {t["name"]: t for t in data["tasks"]}
        for name, off in self.sweep.targets.items():
            target = tasks[name]["target"]
            if off.position is not None:
                target["position"] = [target["position"][k] + values[f"target.{name}.position[{k}]"] for k in range(3)]
            if off.rpy is not None:
                q = s.spec.tasks[list(tasks).index(name)].target.rotation()
                q = dq.qmul(q, dq.quat_from_rpy(*(values[f"target.{name}.rpy[{k}]"] for k in range(3))))
                target["quaternion"], target["rpy"] = [float(x) for x in q / np.linalg.norm(q)], None
            if off.distance is not None:
                target["distance"] = target["distance"] + values[f"target.{name}.distance"]
        for name in self.sweep.gains:
            tasks[name]["gain"] = values[f"gain.{name}"]
        for name, params in self.sweep.controllers.items():
            for p in params:
                data["controllers"][name][p] = values[f"{name}.{p}"]
        data["simulator"] = self._simulator(data["simulator"], values)
        try:
            return Spec.model_validate(data)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(x) for x in first["loc"])
            raise ValueError(f"the sample's spec is invalid at {where}: {first['msg']}") from None

    def _simulator(self, sim: dict, values: dict[str, Any]) -> dict:
        kind = values.get("simulator", sim["type"])
        if kind == "kinematic":
            return {"type": "kinematic"}
        sim = dict(sim) if sim["type"] == "mujoco" else {"type": "mujoco"}
        if "payload" in values:
            dist = dict(sim.get("disturbance") or {})
            dist["payload"] = dict(dist.get("payload") or {}) | {"mass": values["payload"]}
            sim["disturbance"] = dist
        if "noise" in values:
            sim["noise"] = {"std": values["noise"]}
        if "sim_seed" in values:
            sim["seed"] = values["sim_seed"]
        return sim
