"""The controller service: protocol, sessions, load, faults, shutdown, and `run --via`.

Every service here listens on loopback (tcp://127.0.0.1, a free port picked by ZeroMQ) and is
stopped by the test that started it. The in-process ControlStep is the reference: a session's
q̇ must equal it bit for bit on the same inputs.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import selectors
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgpack
import numpy as np
import pytest
import yaml
import zmq
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp.cdts.space import cdts
from cdtsqp.recording.reader import read_recording
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.run.runner import run
from cdtsqp.scenario.retarget import retargeted
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.scenario.spec import Target
from cdtsqp.service import protocol
from cdtsqp.service.bridge import run_via
from cdtsqp.service.client import Client, ServiceError, ServiceTimeout
from cdtsqp.service.host import is_loopback
from cdtsqp.service.protocol import Status, decode, encode, validate_reply
from cdtsqp.service.server import Service, ServiceConfig

ROOT = Path(__file__).resolve().parents[1]
TRAY = ROOT / "tasks" / "nao_tray.yaml"
LOOPBACK = "tcp://127.0.0.1:*"
TIMINGS = {"tick_us_median", "tick_us_p99", "solve_us_median", "solve_us_p99"}


@pytest.fixture(scope="module")
def tray():
    return load_scenario(TRAY)


def inputs(s, seed: int, ticks: int) -> np.ndarray:
    """A smooth joint trajectory near the start (inside the limits): the robot's measurements."""
    rng = np.random.default_rng(seed)
    amp, freq, phase = rng.uniform(0.02, 0.15, s.robot.n), rng.uniform(0.1, 1.0, s.robot.n), rng.uniform(0, 6, s.robot.n)
    t = np.arange(ticks)[:, None] * s.dt
    return np.clip(s.theta0 + amp * np.sin(2 * np.pi * freq * t + phase), s.robot.q_min, s.robot.q_max)


def reference(s, controller: str, qs: np.ndarray) -> np.ndarray:
    step = dataclasses.replace(s, tasks=list(s.tasks)).control_step(controller)
    return np.array([step(q).command.qdot for q in qs])


class Served:
    """`cdtsqp serve` in a subprocess on a free loopback port; stop() sends SIGTERM."""

    def __init__(self, tmp: Path, *args: str, spec: Path = TRAY):
        self.stderr = tmp / "serve.err"
        cmd = [sys.executable, "-c", "from cdtsqp.cli.main import app; app()", "serve", str(spec),
               "--bind", LOOPBACK, "--output", str(tmp / "svc"), *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.stderr.open("w"), cwd=tmp, text=True)
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout=60):
            self.stop()
            raise RuntimeError(f"service did not start: {self.stderr.read_text()}")
        line = self.proc.stdout.readline()
        assert line.startswith("listening on "), line + self.stderr.read_text()
        self.endpoint = line.split()[2]

    def stop(self, timeout: float = 60) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


@pytest.fixture
def served(tmp_path):
    started: list[Served] = []

    def start(*args: str, spec: Path = TRAY) -> Served:
        started.append(Served(tmp_path, *args, spec=spec))
        return started[-1]

    yield start
    for s in started:
        s.stop()


@pytest.fixture
def threaded(tray, tmp_path):
    """A Service in a thread of this process (protocol checks; no signals)."""
    services = []

    def start(**kw) -> Service:
        kw = {"bind": LOOPBACK, "output": tmp_path / "svc", "record": False, **kw}
        svc = Service(tray, ServiceConfig(**kw))
        th = threading.Thread(target=svc.serve, kwargs={"handle_signals": False}, daemon=True)
        th.start()
        services.append((svc, th))
        return svc

    yield start
    for svc, th in services:
        svc.stop()
        th.join(30)


def raw_request(endpoint: str, frames: list[bytes], timeout_ms: int = 5000) -> dict:
    """Send raw frames from a fresh DEALER and return the decoded reply."""
    sock = zmq.Context.instance().socket(zmq.DEALER)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(endpoint)
    try:
        sock.send_multipart(frames)
        assert sock.poll(timeout_ms), "no reply"
        reply = decode(sock.recv(), max_frame=1 << 30)
        validate_reply(reply)
        return reply
    finally:
        sock.close()


def hello_of(s) -> tuple[str, tuple[str, ...]]:
    return s.robot.name, s.robot.joint_names


# ------------------------------------------------------------------ protocol


def test_schema_file_is_generated_from_the_models():
    path = ROOT / "docs" / "protocol.schema.json"
    assert path.read_text() == protocol.schema_text(), "regenerate: python -m cdtsqp.service.protocol > docs/protocol.schema.json"
    schema = json.loads(path.read_text())
    for name in ("Hello", "Tick", "SetTargets", "Bye", "Welcome", "CommandReply", "Ack", "Goodbye", "ErrorReply"):
        assert name in schema["$defs"]
    assert schema["x-status-codes"]["NON_FINITE"] == Status.NON_FINITE


def test_frames_round_trip_exactly_and_bad_frames_have_codes():
    x = np.random.default_rng(0).normal(size=10)
    assert np.array_equal(decode(encode({"q": x.tolist()}))["q"], x)  # float64 round trip
    for frame, code in [(b"\xc1garbage", Status.BAD_FRAME), (msgpack.packb([1, 2]), Status.BAD_FRAME),
                        (msgpack.packb({"a": 1}) + b"x", Status.BAD_FRAME),
                        (b"\x00" * (protocol.MAX_FRAME + 1), Status.FRAME_TOO_LARGE)]:
        with pytest.raises(protocol.FrameError) as exc:
            decode(frame)
        assert exc.value.status == code


def test_loopback_detection():
    assert all(is_loopback(e) for e in ("tcp://127.0.0.1:5555", "tcp://localhost:1", "tcp://[::1]:2", "ipc:///tmp/x"))
    assert not any(is_loopback(e) for e in ("tcp://0.0.0.0:5555", "tcp://*:5555", "tcp://10.0.0.1:1", "tcp://eth0:1"))


def test_serve_refuses_a_remote_bind_and_a_bad_spec(tmp_path):
    r = CliRunner().invoke(app, ["serve", str(TRAY), "--bind", "tcp://0.0.0.0:5555"])
    assert r.exit_code == 2 and "--allow-remote" in r.output
    r = CliRunner().invoke(app, ["serve", str(TRAY), "--bind", LOOPBACK, "--no-log", "--realtime", "500"])
    assert r.exit_code == 2 and "SCHED_FIFO priority" in r.output
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: nao_h25\ndt: -1\n")
    r = CliRunner().invoke(app, ["serve", str(bad)])
    assert r.exit_code == 2 and "bad.yaml" in r.output


def test_hello_is_checked_against_the_spec(threaded, tray):
    svc = threaded(max_sessions=2)
    name, joints = hello_of(tray)
    with Client(svc.endpoint) as c:
        for kw, code in [(dict(robot="panda_dual", joint_names=joints), Status.ROBOT_MISMATCH),
                         (dict(robot=name, joint_names=joints[::-1]), Status.ROBOT_MISMATCH),
                         (dict(robot=name, joint_names=joints, controller="nope"), Status.UNKNOWN_CONTROLLER)]:
            with pytest.raises(ServiceError) as exc:
                c.hello(**kw)
            assert exc.value.status == code
        reply = c.request({"type": "hello", "version": 99, "robot": name, "joint_names": list(joints)})
        assert reply["status"] == Status.VERSION_MISMATCH
        w = [Client(svc.endpoint) for _ in range(3)]
        w[0].hello(name, joints), w[1].hello(name, joints)
        with pytest.raises(ServiceError) as exc:
            w[2].hello(name, joints)
        assert exc.value.status == Status.SERVICE_FULL
        w[0].bye()
        w[2].hello(name, joints)  # a freed slot is usable again
        assert validate_reply(w[2].welcome).controller == "cf-pinv"  # the spec's first by default
        for x in w:
            x.__exit__()
    # a REQ socket (empty delimiter frame) gets the same service
    sock = zmq.Context.instance().socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(svc.endpoint)
    sock.send(encode({"type": "hello", "version": 1, "robot": name, "joint_names": list(joints)}))
    assert sock.poll(5000) and decode(sock.recv())["type"] == "welcome"
    sock.close()


def test_targets_change_the_command_like_a_rebuilt_task_and_bad_ones_change_nothing(threaded, tray):
    svc = threaded()
    qs = inputs(tray, 7, 40)
    new = {"hands_apart": {"distance": 0.27}, "tray_pose": {"position": [0.0, 0.0, 0.01], "rpy": [0, 0, 0],
                                                              "relative": True}}
    with Client(svc.endpoint) as c:
        c.hello(*hello_of(tray), controller="qp-sri")
        ref = dataclasses.replace(tray, tasks=list(tray.tasks)).control_step("qp-sri")
        got, want, last_xr = [], [], None
        for k, q in enumerate(qs):
            if k == 10:  # bad targets: each refused, nothing applied (not even the good one in the batch)
                for bad, code in [({"nope": {"distance": 0.2}}, Status.BAD_TARGET),
                                  ({"hands_apart": {"position": [0, 0, 1]}}, Status.BAD_TARGET),
                                  ({"hands_apart": {"distance": 0.2}, "mirrored": {"rpy": [0, float("nan"), 0]}},
                                   Status.NON_FINITE)]:
                    with pytest.raises(ServiceError) as exc:
                        c.set_targets(bad)
                    assert exc.value.status == code
                    r = c.request({"type": "tick", "session": c.session, "seq": c.seq + 1, "t": 0.0,
                                   "q": q.tolist(), "targets": bad})
                    assert r["status"] == code
            targets = new if k == 20 else None
            if targets:  # the in-process equivalent: fresh tasks with the new targets, relative to this q
                start = lambda q=q, xr=last_xr: cdts(arm_poses(tray.robot, q), xr)
                ref.tasks[:] = retargeted(ref.tasks, {n: Target(**v) for n, v in targets.items()},
                                                   tray, start)
            got.append(c.tick(q, k * tray.dt, targets=targets).qdot)
            res = ref(q)
            want.append(res.command.qdot)
            last_xr = res.cdts.x_r
        assert np.array_equal(np.array(got), np.array(want))
        ack = c.set_targets({"hands_apart": {"distance": 0.3}})
        assert np.allclose(ack["hands_apart"], [0.09])  # d² [m²]


def test_a_command_is_never_nan_and_says_when_it_is_not_the_law(threaded, tray):
    svc = threaded()
    with Client(svc.endpoint) as c:
        c.hello(*hello_of(tray), controller="qp-sri")
        session = svc.sessions[c.session]
        law = session.step

        def failing(theta):
            raise np.linalg.LinAlgError("SVD did not converge")

        def nan_law(theta):
            res = law(theta)
            return res._replace(command=res.command._replace(qdot=np.full(tray.robot.n, np.nan)))

        def fallback(theta):
            res = law(theta)
            return res._replace(command=res.command._replace(qdot=np.zeros(tray.robot.n), fallback=True,
                                                             status="solver failed"))

        for stub, status in [(failing, Status.SAFE_STOP), (nan_law, Status.SAFE_STOP), (fallback, Status.FALLBACK),
                             (law, Status.OK)]:
            session.step = stub
            cmd = c.tick(tray.theta0, 0.0)
            assert cmd.status == status and cmd.fallback == (status != Status.OK)
            assert np.isfinite(cmd.qdot).all()
            if status == Status.SAFE_STOP:
                assert not cmd.qdot.any() and "safe stop" in cmd.solver_status
        log = session.log
        assert log.ticks == 4 and list(log.fallback) == [True, True, True, False]
        assert [e.level for e in log.events] == ["error", "error", "warn"]


# ------------------------------------------------------------------ load


def test_four_clients_5000_ticks_each_match_the_in_process_controller(served, tray):
    svc = served("--controller", "cf-sri", "--no-log", "--quiet")
    n_clients, ticks = 4, 5000
    qs = [inputs(tray, seed, ticks) for seed in range(n_clients)]
    out: dict[int, dict] = {}

    def client(i: int) -> None:
        seqs, sessions, qdots = [], set(), np.empty((ticks, tray.robot.n))
        with Client(svc.endpoint, timeout=10) as c:
            c.hello(*hello_of(tray))
            for k in range(ticks):
                r = c.request({"type": "tick", "session": c.session, "seq": k, "t": k * tray.dt, "q": qs[i][k].tolist()})
                seqs.append(r["seq"]), sessions.add(r["session"])
                qdots[k] = r["qdot"]
            own = c.session
            bye = c.bye()
        out[i] = {"seqs": seqs, "sessions": sessions, "own": own, "qdot": qdots, "ticks": bye.ticks}

    threads = [threading.Thread(target=client, args=(i,)) for i in range(n_clients)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(300)
    assert sorted(out) == list(range(n_clients))
    assert len({o["own"] for o in out.values()}) == n_clients
    for i, o in out.items():
        assert o["seqs"] == list(range(ticks)) and o["sessions"] == {o["own"]} and o["ticks"] == ticks
        want = reference(tray, "cf-sri", qs[i])
        assert np.array_equal(o["qdot"], want), f"client {i}: max diff {np.abs(o['qdot'] - want).max()}"
        assert np.isfinite(o["qdot"]).all()
    assert svc.stop() == 0


# ------------------------------------------------------------------ faults


def _killed_client(endpoint: str, ticks: int) -> subprocess.Popen:
    code = f"""
import sys, numpy as np
from cdtsqp.service.client import Client
from cdtsqp.scenario.scenario import load_scenario
s = load_scenario({str(TRAY)!r})
c = Client({endpoint!r}, timeout=10)
c.hello(s.robot.name, s.robot.joint_names)
for k in range({ticks}):
    c.tick(s.theta0, k * s.dt)
print(c.session, flush=True)
sys.stdin.read()  # wait to be killed
"""
    return subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def test_faults_leave_other_sessions_unaffected(served, tray, tmp_path):
    timeout = 2.0  # [s] long enough that a loaded machine never idles the watched session out
    svc = served("--controller", "cf-sri", "--timeout", str(timeout), "--quiet")
    qs = inputs(tray, 11, 4000)  # the watched session ticks while a slow machine starts the victim
    watch = Client(svc.endpoint, timeout=30)
    watch.hello(*hello_of(tray))
    got: list[np.ndarray] = []

    def tick_watch(n: int = 1) -> None:
        for _ in range(n):
            k = len(got)
            got.append(watch.tick(qs[k], k * tray.dt).qdot)

    def keep_alive(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            tick_watch()
            time.sleep(0.02)

    tick_watch(20)
    # a client killed mid-session: its session times out, its recording is written
    victim = _killed_client(svc.endpoint, 25)
    sel = selectors.DefaultSelector()
    sel.register(victim.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + 60
    while not sel.select(timeout=0.02) and time.monotonic() < deadline:
        tick_watch()  # keep our session alive while the victim starts
    victim_sid = victim.stdout.readline().strip()
    victim.kill()
    victim.wait()
    tick_watch(5)
    # garbage, a 10 MB frame, a bad multipart layout
    assert raw_request(svc.endpoint, [b"\x93\xff garbage"])["status"] == Status.BAD_FRAME
    assert raw_request(svc.endpoint, [os.urandom(10 * 1024 * 1024)])["status"] == Status.FRAME_TOO_LARGE
    assert raw_request(svc.endpoint, [b"a", b"b", b"c"])["status"] == Status.BAD_FRAME
    assert raw_request(svc.endpoint, [encode({"type": "tick", "session": watch.session})])["status"] == Status.BAD_MESSAGE
    tick_watch(5)
    # bad ticks on the watched session: refused with their code, and its state is unchanged
    k = len(got)
    bad = [({"q": [float("nan")] + qs[k][1:].tolist()}, Status.NON_FINITE),
           ({"t": float("inf")}, Status.NON_FINITE),
           ({"q": qs[k][:-1].tolist()}, Status.BAD_LENGTH),
           ({"seq": watch.seq}, Status.BAD_SEQUENCE), ({"seq": watch.seq - 3}, Status.BAD_SEQUENCE),
           ({"session": "0123456789abcdef"}, Status.UNKNOWN_SESSION),
           ({"q": "not a list"}, Status.BAD_MESSAGE), ({"seq": True}, Status.BAD_MESSAGE),
           ({"type": "tack"}, Status.UNKNOWN_TYPE)]
    for change, code in bad:
        msg = {"type": "tick", "session": watch.session, "seq": watch.seq + 1, "t": k * tray.dt,
               "q": qs[k].tolist(), **change}
        reply = watch.request(msg)
        validate_reply(reply)
        assert reply["type"] == "error" and reply["status"] == code, (change, reply)
    tick_watch(5)
    # a stale session: idle past the timeout, then refused; meanwhile the victim's session is swept
    stale = Client(svc.endpoint, timeout=10)
    stale.hello(*hello_of(tray))
    stale_rec = stale.welcome["recording"]
    stale.tick(qs[0], 0.0)
    keep_alive(2.5 * timeout)
    for sid in (stale.session, victim_sid):
        r = watch.request({"type": "tick", "session": sid, "seq": 10**6, "t": 0.0, "q": qs[0].tolist()})
        assert r["status"] == Status.UNKNOWN_SESSION
    with pytest.raises(ServiceError) as exc:
        stale.tick(qs[1], tray.dt)
    assert exc.value.status == Status.UNKNOWN_SESSION
    stale.close()
    tick_watch(max(0, 400 - len(got)))
    watch.bye()
    watch.close()
    assert np.array_equal(np.array(got), reference(tray, "cf-sri", qs[: len(got)]))
    assert svc.stop() == 0
    for sid, ticks in [(victim_sid, 25), (stale.welcome["session"], 1), (watch.welcome["session"], len(got))]:
        (path,) = (tmp_path / "svc").glob(f"*-{sid}-*.rrd")
        assert read_recording(path).ticks == ticks
    assert Path(stale_rec).is_file()


def test_sigterm_during_load_exits_cleanly_with_complete_recordings(served, tray, tmp_path):
    svc = served("--controller", "cf-sri", "--timeout", "30", "--quiet")
    qs = inputs(tray, 3, 100000)
    replies: dict[str, list[np.ndarray]] = {}
    started = threading.Barrier(4)

    def client() -> None:
        c = Client(svc.endpoint, timeout=3)
        c.hello(*hello_of(tray))
        mine = replies.setdefault(c.session, [])
        started.wait()
        try:
            for k in range(len(qs)):
                mine.append(c.tick(qs[k], k * tray.dt).qdot)
        except ServiceTimeout:
            pass  # the service stopped between our send and its reply
        c.close()

    threads = [threading.Thread(target=client) for _ in range(3)]
    for th in threads:
        th.start()
    started.wait()
    while min((len(v) for v in replies.values()), default=0) < 150:
        time.sleep(0.05)
    assert svc.stop() == 0
    for th in threads:
        th.join(30)
    err = svc.stderr.read_text()
    assert "3 recordings written" in err, err
    assert re.search(r"control step p50 / p99 / max \d+ / \d+ / \d+ µs", err), err  # (service/stats.py)
    for sid, mine in replies.items():
        (path,) = (tmp_path / "svc").glob(f"*-{sid}-*.rrd")
        log = read_recording(path)
        assert log.ticks == len(mine) >= 150  # every answered tick recorded, none more
        assert np.array_equal(log.qdot, np.array(mine))


# ------------------------------------------------------------------ run --via


def _short_spec(tmp: Path, src: Path, duration: float) -> Path:
    data = yaml.safe_load(src.read_text())
    data.update(duration=duration, output=str(tmp / "logs"))
    out = tmp / src.name
    out.write_text(yaml.safe_dump(data))
    return out


def test_via_equals_in_process_tick_for_tick(threaded, tray):
    svc = threaded(record=False)
    for name in ("qp-sri", "cf-sri"):
        a, b = run(tray, name), run_via(tray, name, svc.endpoint)
        assert a.stopped is None and b.stopped is None
        for col in ("q", "qdot", "err", "sigma_min", "damping", "chi", "x1", "x2", "x_a", "x_r", "fallback"):
            assert np.array_equal(getattr(a.log, col), getattr(b.log, col)), (name, col)
        da, db = a.summary.to_dict(), b.summary.to_dict()
        assert {k: v for k, v in da.items() if k not in TIMINGS} == {k: v for k, v in db.items() if k not in TIMINGS}
        assert a.summary.converged


def test_via_mujoco_is_tick_for_tick_too(tmp_path):
    spec = _short_spec(tmp_path, ROOT / "tasks" / "nao_tray_physical.yaml", 0.5)
    s = load_scenario(spec)
    svc = Service(s, ServiceConfig(bind=LOOPBACK, record=False))
    th = threading.Thread(target=svc.serve, kwargs={"handle_signals": False}, daemon=True)
    th.start()
    try:
        name = next(iter(s.spec.controllers))
        a, b = run(s, name), run_via(s, name, svc.endpoint)
        assert a.log.ticks == b.log.ticks == s.ticks and b.log.meta.simulator == "mujoco"
        assert np.array_equal(a.log.q, b.log.q) and np.array_equal(a.log.qdot, b.log.qdot)
    finally:
        svc.stop()
        th.join(30)


def test_cli_run_via_gives_the_in_process_summary(served, tmp_path):
    spec = _short_spec(tmp_path, TRAY, 1.0)
    svc = served("--no-log", "--quiet", spec=spec)
    cli = CliRunner()
    args = ["run", str(spec), "-c", "qp-sri", "-c", "cf-dls", "--json", "--no-log"]
    via, local = cli.invoke(app, args + ["--via", svc.endpoint]), cli.invoke(app, args)
    assert via.exit_code == 0 and local.exit_code == 0, via.output + local.output
    for x, y in zip(json.loads(via.stdout)["runs"], json.loads(local.stdout)["runs"]):
        sx, sy = ({k: v for k, v in r["summary"].items() if k not in TIMINGS} for r in (x, y))
        assert sx == sy
    # a service running another spec, or none at all, is a clear error (exit 2)
    other = served("--no-log", "--quiet", spec=ROOT / "tasks" / "nao_tray_physical.yaml")
    r = cli.invoke(app, args + ["--via", other.endpoint])
    assert r.exit_code == 2 and "serve the same spec" in r.output
    other.stop()
    r = cli.invoke(app, ["run", str(spec), "-c", "cf-dls", "--no-log", "--via", other.endpoint])
    assert r.exit_code == 2 and "no reply" in r.output
