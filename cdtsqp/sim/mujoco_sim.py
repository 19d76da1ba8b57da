"""MuJoCo backend: the robot's own MJCF with servos, gravity, soft joint stops and disturbances.

The model file is the one Pinocchio reads (``robot.model_path``), or the copy ``robots add`` wrote
for a URDF (the descriptor's ``mujoco.model``, with its contact exclusions); actuators are added here
through ``mujoco.MjSpec``, so robot files stay actuator-free. The controller sees the simulated
``qpos`` mapped to Θ by joint name (plus optional seeded Gaussian noise), never the command.

Actuation (per joint, from the descriptor's ``actuation`` block or the sim spec):
- ``position`` (default; NAO is position controlled): a servo on the integrated command
  ``q_cmd += q̇ dt``, ``τ = kp (q_cmd − q) + kv (q̇_cmd − q̇)``: MuJoCo's position actuator
  plus a velocity feed-forward motor of gain kv, so a ramp is tracked without the kv·q̇/kp lag.
  Within a tick ``q_cmd`` ramps linearly over the substeps. Like the NAO firmware, the command
  is clipped at the joint range (``integrate_with_stops``); a clipped joint gets no feed-forward.
  ``kv`` unset or 0: critically damped at the model's reference pose (MuJoCo ``dampratio = 1``).
- ``velocity``: ``τ = kv (q̇ − q̇_meas)``, the raw command, pushing into a stop if told to.
- ``forcerange`` limits the *total* actuator torque on each joint (the joint's ``actfrcrange``).

Stops: joint ranges are the robot's ``q_min``/``q_max`` as limited joints. MuJoCo's stops are
soft: ``solreflimit = (2·timestep, 1)`` (the stiffest MuJoCo integrates stably) and
``solimplimit = (0.99, 0.999, 0.001)``. Measured on NAO (1 ms step, all joints driven at 2 rad/s
into a stop for 2 s): position mode peak penetration ≤ 3 mrad (kp 10 to 30); velocity mode
≤ 0.024 rad peak, ≤ 1.3 mrad steady (kv 0.5 to 2, forcerange = NAO effort). MuJoCo's default
``solreflimit = (0.02, 1)`` gave up to 0.96 rad in velocity mode, NAO's links being so light.
``at_stop[j]``: the true (noise-free) position is within ``stop_tol`` of, or past, a bound *and*
the command drives the joint into that stop: in position mode the integrated command was cut at
the range this tick (as the kinematic simulator's ``blocked``), in velocity mode ``q + q̇ dt``
passes the bound. A joint that merely rests at a limit a controller respects (the QP's position
bounds: q̇ ≤ γ (q_max − Θ)/dt) is not at a stop, even where gravity leans it on the stop; a
servo whose reference is clipped while gravity holds the joint up to ``stop_tol`` short of the
bound is. A joint started outside its range is pushed back by the stop.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from cdtsqp.errors import InputError, NumericalError, RobotError, SpecError
from cdtsqp.sim.actuation import resolve_actuation
from cdtsqp.sim.base import (
    StopState,
    StopTracker,
    check_command,
    check_theta0,
    integrate_with_stops,
)
from cdtsqp.sim.config import MujocoSimConfig
from cdtsqp.sim.render import RenderResult, render_frames

try:
    import mujoco
except RuntimeError as _err:  # mujoco rejects an invalid MUJOCO_GL at import
    raise InputError("environment", "MUJOCO_GL", "egl, osmesa or unset",
                     repr(os.environ.get("MUJOCO_GL"))) from _err

STOP_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
TRAY = "cdtsqp_tray"
# A carried tray's halves sit this share of the way from each hand to the tray's centre [1]: a uniform
# tray of weight m g and span L clamped in both hands loads each with m g / 2 and the end moment
# m g L / 12; a half (m/2) at L/6 from its hand gives both (at the hand: no moment; at the centre: 3×).
CARRIED_LEVER = 1.0 / 3.0
_TRUE = mujoco.mjtLimited.mjLIMITED_TRUE
_JOINT = mujoco.mjtTrn.mjTRN_JOINT


class MujocoSim(StopState):
    """One MuJoCo model and data for one robot and ``MujocoSimConfig``.

    Attributes beyond the Simulator protocol: ``model``/``data`` (MjModel/MjData), ``timestep``
    [s], ``q_cmd`` (commanded position, [rad]), ``actuation`` (resolved gains), ``frames``.
    """

    name = "mujoco"

    def __init__(self, robot, config: MujocoSimConfig, source: str = "sim"):
        self.robot, self.config, self.source = robot, config, source
        self.n = int(robot.n)
        self.q_min = np.asarray(robot.q_min, dtype=np.float64).copy()  # [rad]
        self.q_max = np.asarray(robot.q_max, dtype=np.float64).copy()  # [rad]
        self.actuation = resolve_actuation(robot, config.actuation, source)
        path = getattr(robot, "mujoco_path", None) or robot.model_path
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except ValueError as err:
            hint = " (for a URDF, `cdtsqp robots add` writes one: the descriptor's mujoco.model)" \
                if Path(path) == Path(robot.model_path) and Path(path).suffix.lower() == ".urdf" else ""
            raise RobotError(str(path), "", f"a model file MuJoCo can load{hint}", str(err)) from None
        self._exclude_contacts(spec)
        self.timestep = float(spec.option.timestep if config.timestep == "model" else config.timestep)
        self._setup_options(spec)
        self._setup_joints(spec)
        self._hold_other_joints(spec)
        self._add_actuators(spec)
        payload = config.disturbance.payload if config.disturbance else None
        if payload is not None:
            self._add_tray(spec, payload)
        self.model = m = spec.compile()
        _place_base(m, getattr(robot, "base", None))
        self.data = mujoco.MjData(m)
        ids = [m.joint(j).id for j in robot.joint_names]
        self._qadr = m.jnt_qposadr[ids].copy()
        if self.actuation.type == "position":  # feed-forward gain = the servo's kv (as compiled)
            kv = -m.actuator_biasprm[: self.n, 2]
            m.actuator_gainprm[self.n : 2 * self.n, 0] = kv
            self.kv = kv.copy()
        else:
            self.kv = m.actuator_gainprm[: self.n, 0].copy()
        self._push_body = self._find_push_body()
        self._substeps: dict[float, int] = {}
        self._stops = StopTracker(self.n)
        self.q_cmd = np.zeros(self.n)  # [rad] commanded position (explicit state, reset by reset())
        self.frames: list[np.ndarray] = []  # qpos snapshots for render_frames()
        self.tick = 0
        self._rng = np.random.default_rng(config.seed)

    # ------------------------------------------------------------------ model building

    def _exclude_contacts(self, spec) -> None:
        """The descriptor's ``mujoco.exclude`` body pairs: no contacts between them."""
        src = str(getattr(self.robot, "descriptor_path", "robot"))
        for i, pair in enumerate(getattr(self.robot, "contact_exclude", ())):
            for name in pair:
                if spec.body(name) is None:
                    raise RobotError(src, f"mujoco.exclude[{i}]", "two body names of the MuJoCo model", got=repr(name))
            spec.add_exclude(bodyname1=pair[0], bodyname2=pair[1])

    def initial_contacts(self) -> list[tuple[str, str]]:
        """Body pairs in contact now (after :meth:`reset`: at the initial pose), sorted by name."""
        m, d = self.model, self.data
        return sorted({tuple(sorted((m.body(m.geom_bodyid[c.geom1]).name, m.body(m.geom_bodyid[c.geom2]).name)))
                       for c in d.contact[: d.ncon]})

    @property
    def reset_warnings(self) -> list[str]:
        """One sentence per problem of the initial state (the runner logs them as warn events at tick 0)."""
        pairs = self.initial_contacts()
        if not pairs:
            return []
        return [f"{len(pairs)} body pair(s) in contact at the initial pose: "
                + ", ".join(f"{a}–{b}" for a, b in pairs)
                + " (they push the arms from the start; switch a pair off in the descriptor's mujoco.exclude)"]

    def _setup_options(self, spec) -> None:
        spec.option.timestep = self.timestep
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # implicit in the servo damping
        spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
        if not np.any(spec.option.gravity):
            spec.option.gravity = [0.0, 0.0, -9.81]  # [m/s²]

    def _setup_joints(self, spec) -> None:
        act = self.actuation
        for i, name in enumerate(self.robot.joint_names):
            j = spec.joint(name)
            if j is None:
                raise RobotError(str(self.robot.model_path), "", f"a joint named {name!r}")
            j.limited = _TRUE
            j.range = [self.q_min[i], self.q_max[i]]
            j.solref_limit = [2.0 * self.timestep, 1.0]  # [s], damping ratio
            j.solimp_limit = list(STOP_SOLIMP)
            if np.isfinite(act.force_lo[i]) or np.isfinite(act.force_hi[i]):
                j.actfrclimited = _TRUE
                j.actfrcrange = [max(act.force_lo[i], -1e10), min(act.force_hi[i], 1e10)]

    def _hold_other_joints(self, spec) -> None:
        """Joints outside Θ (a torso, a head, fingers, wheels) are held at 0, where Pinocchio keeps
        them (its neutral configuration): a joint equality each, so gravity cannot move them."""
        theta = set(self.robot.joint_names)
        for j in spec.joints:
            if j.name not in theta and j.type in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
                spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, objtype=mujoco.mjtObj.mjOBJ_JOINT, name1=j.name,
                                  data=np.zeros(12), solref=[2.0 * self.timestep, 1.0])

    def _add_actuators(self, spec) -> None:
        act = self.actuation
        for i, name in enumerate(self.robot.joint_names):
            a = spec.add_actuator(name=f"cdtsqp_{act.type}_{name}", target=name, trntype=_JOINT)
            if act.type == "velocity":
                a.set_to_velocity(kv=float(act.kv[i]))
            elif act.kv is None or act.kv[i] == 0:
                a.set_to_position(kp=float(act.kp[i]), dampratio=1.0)
            else:
                a.set_to_position(kp=float(act.kp[i]), kv=float(act.kv[i]))
        if act.type == "position":
            for name in self.robot.joint_names:  # ctrl = q̇_cmd; gain set to kv after compile
                spec.add_actuator(name=f"cdtsqp_ff_{name}", target=name, trntype=_JOINT).set_to_motor()

    def _add_tray(self, spec, payload) -> None:
        """The payload (no contacts), grasped at reset by :meth:`_grasp_tray` (see PayloadConfig).

        ``rigid``: a free box of the payload's mass welded to both hand sites. ``carried``: two
        bodies of half its mass and half its inertia, one fixed to each hand body a third of the
        way from the hand to the tray's centre (:data:`CARRIED_LEVER`); hand 1's draws the box."""
        hx, hy, hz = payload.size  # [m] half sizes
        m = payload.mass  # [kg]
        inertia = [m / 3 * (hy**2 + hz**2), m / 3 * (hx**2 + hz**2), m / 3 * (hx**2 + hy**2)]  # [kg m²]
        self._hand_sites = [self._hand_site(spec, k) for k in range(2)]
        self._carried = payload.grasp == "carried"
        if self._carried:
            for k, site in enumerate(self._hand_sites):
                half = spec.site(site).parent.add_body(name=f"{TRAY}_half{k + 1}")
                half.explicitinertial = True
                half.mass, half.inertia = m / 2, [i / 2 for i in inertia]
                if k == 0:
                    half.add_geom(**_tray_geom(payload.size))
            return
        tray = spec.worldbody.add_body(name=TRAY)
        tray.add_freejoint()
        tray.explicitinertial = True
        tray.mass, tray.inertia = m, inertia
        tray.add_geom(**_tray_geom(payload.size))
        for k, hand in enumerate(self._hand_sites):
            tray.add_site(name=f"{TRAY}_grip{k + 1}")
            spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_SITE,
                              name1=hand, name2=f"{TRAY}_grip{k + 1}",
                              solref=[10.0 * self.timestep, 1.0])

    def _hand_site(self, spec, k: int) -> str:
        """The MJCF site of end-effector k (a site is added at a body's origin if the frame is a body)."""
        frame = _end_effectors(self.robot)[k]
        if spec.site(frame) is not None:
            return frame
        body = spec.body(frame)
        if body is None:
            raise RobotError(str(self.robot.model_path), "", f"a site or body named {frame!r} (end-effector {k + 1})")
        body.add_site(name=f"cdtsqp_ee{k + 1}")
        return f"cdtsqp_ee{k + 1}"

    def _find_push_body(self) -> int | None:
        push = self.config.disturbance.push if self.config.disturbance else None
        if push is None:
            return None
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, push.body)
        if bid < 0:
            bodies = [self.model.body(b).name for b in range(1, self.model.nbody)]
            raise SpecError(self.source, "simulator.disturbance.push.body", f"a body of the model, one of {bodies}",
                            repr(push.body))
        return bid

    # ------------------------------------------------------------------ Simulator protocol

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, theta0: np.ndarray) -> np.ndarray:
        m, d = self.model, self.data
        theta0 = check_theta0(self.robot, theta0, self.source)
        mujoco.mj_resetData(m, d)
        d.qpos[self._qadr] = theta0
        self.q_cmd = theta0.copy()
        d.ctrl[: self.n] = theta0 if self.actuation.type == "position" else 0.0
        mujoco.mj_forward(m, d)
        if self.config.disturbance and self.config.disturbance.payload:
            self._grasp_tray()
        self._stops.reset()
        self._rng = np.random.default_rng(self.config.seed)
        self.tick = 0
        self.frames = []
        self._record_frame()
        return self._measure()

    def step(self, qdot: np.ndarray, dt: float) -> np.ndarray:
        m, d, n = self.model, self.data, self.n
        qdot = check_command(qdot, dt, n, self.tick, self.source)
        k = self._substeps.get(dt) or self._substep_count(dt)
        q_old = self.q_cmd
        self.q_cmd, blocked = integrate_with_stops(q_old, qdot, dt, self.q_min, self.q_max)
        if self.actuation.type == "position":
            d.ctrl[n:] = np.where(blocked, 0.0, qdot)
            delta = (self.q_cmd - q_old) / k
        else:
            d.ctrl[:] = qdot
        if self.actuation.type == "velocity" and self._push_body is None:
            mujoco.mj_step(m, d, k)  # nothing changes between substeps
        else:
            for i in range(k):
                if self.actuation.type == "position":
                    d.ctrl[:n] = q_old + (i + 1) * delta
                if self._push_body is not None:
                    self._apply_push()
                mujoco.mj_step(m, d)
        q = d.qpos[self._qadr]
        if not np.all(np.isfinite(q)):
            raise NumericalError(self.tick, "MuJoCo state became non-finite (the simulation diverged)")
        tol = self.config.stop_tol
        if self.actuation.type == "position":
            into = blocked  # the command asked past the range and was cut
        else:
            q_next = q + qdot * dt
            into = (q_next > self.q_max) | (q_next < self.q_min)
        self._stops.update(into & (((q >= self.q_max - tol) & (qdot > 0)) | ((q <= self.q_min + tol) & (qdot < 0))))
        self.tick += 1
        self._record_frame()
        return self._measure()

    # ------------------------------------------------------------------ helpers

    def _substep_count(self, dt: float) -> int:
        k = round(dt / self.timestep)
        if k < 1 or abs(k * self.timestep - dt) > 1e-9:
            raise InputError(self.source, "dt", f"a whole multiple of the MuJoCo timestep {self.timestep} s "
                             "(set simulator.timestep to a divisor of dt)", f"{dt} s")
        self._substeps[dt] = k
        return k

    def _measure(self) -> np.ndarray:
        q = self.data.qpos[self._qadr].copy()
        if self.config.noise is not None and self.config.noise.std > 0:
            q += self._rng.normal(0.0, self.config.noise.std, self.n)
        return q

    def _apply_push(self) -> None:
        push = self.config.disturbance.push
        on = push.start <= self.data.time < push.start + push.duration
        self.data.xfrc_applied[self._push_body, :3] = push.force if on else 0.0

    def _grasp_tray(self) -> None:
        """Place the tray midway between the hands, world-aligned, and grasp it where the hands are
        (``rigid``: weld frames at the hands' poses; ``carried``: each half fixed to its hand)."""
        m, d = self.model, self.data
        hands = [m.site(s).id for s in self._hand_sites]
        centre = 0.5 * (d.site_xpos[hands[0]] + d.site_xpos[hands[1]])
        if self._carried:
            for k, h in enumerate(hands):
                half, body = m.body(f"{TRAY}_half{k + 1}").id, m.site_bodyid[h]
                R = d.xmat[body].reshape(3, 3)
                at = d.site_xpos[h] + CARRIED_LEVER * (centre - d.site_xpos[h])  # [m] world
                m.body_pos[half] = R.T @ (at - d.xpos[body])  # [m] in the hand body's frame
                mujoco.mju_mat2Quat(m.body_quat[half], R.T.reshape(-1))  # world-aligned now
                if k == 0:  # hand 1's half draws the whole box, at the tray's centre
                    m.geom_pos[m.body_geomadr[half]] = centre - at
            mujoco.mj_forward(m, d)
            return
        adr = m.jnt_qposadr[m.body(TRAY).jntadr[0]]
        d.qpos[adr : adr + 7] = [*centre, 1.0, 0.0, 0.0, 0.0]
        for k, h in enumerate(hands):
            grip = m.site(f"{TRAY}_grip{k + 1}").id
            m.site_sameframe[grip] = 0  # compiled at the body origin; no longer there
            m.site_pos[grip] = d.site_xpos[h] - centre  # tray frame = world orientation
            mujoco.mju_mat2Quat(m.site_quat[grip], d.site_xmat[h])
        mujoco.mj_forward(m, d)

    def _record_frame(self) -> None:
        render = self.config.render
        if render is not None and self.tick % render.every == 0:
            self.frames.append(self.data.qpos.copy())

    def render_frames(self, out_dir: str | Path, **kwargs) -> RenderResult:
        """Write the recorded frames (one every ``render.every`` ticks) as PNGs; see render.py."""
        render = self.config.render
        if render is None or not self.frames:
            raise SpecError(self.source, "simulator.render", "a render block {width, height, every} to record frames")
        cam = getattr(self.robot, "camera", None) or {}
        for key in ("azimuth", "elevation", "distance", "lookat"):  # the descriptor's mujoco.camera
            if cam.get(key) is not None:
                kwargs.setdefault(key, cam[key])
        return render_frames(self.model, np.array(self.frames), out_dir, render.width, render.height, **kwargs)


def _place_base(m, base) -> None:
    """Move the model's root bodies to the robot's world placement ``base`` (pinocchio SE3 or None)."""
    if base is None or base.isIdentity(0.0):
        return
    R, p = np.asarray(base.rotation), np.asarray(base.translation)
    qb = np.empty(4)
    mujoco.mju_mat2Quat(qb, R.reshape(-1))
    for b in np.flatnonzero(m.body_parentid == 0)[1:]:  # children of the world (skip the world)
        if m.body(b).name == TRAY:
            continue
        m.body_pos[b] = R @ m.body_pos[b] + p
        mujoco.mju_mulQuat(m.body_quat[b], qb, m.body_quat[b].copy())


def _tray_geom(size) -> dict:
    """The tray's box geom (half sizes [m]): drawn, massless (the body holds the mass), no contacts."""
    return dict(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(size), contype=0, conaffinity=0,
                rgba=[0.55, 0.35, 0.2, 1.0], mass=0.0)


def _end_effectors(robot) -> list[str]:
    """The two end-effector frame names, from the robot (``ee_frames``) or its descriptor arms."""
    names = getattr(robot, "ee_frames", None)
    if names is None and getattr(robot, "descriptor", None) is not None:
        names = [arm.end_effector for arm in robot.descriptor.arms]
    if names is None or len(names) != 2:
        raise RobotError(str(getattr(robot, "model_path", "robot")), "arms", "two end-effector frames")
    return list(names)
