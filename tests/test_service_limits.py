"""The service's limits (docs/protocol.md, "Limits"): memory per closed session, no file for a
session without ticks, per-client sessions, hello rate, the token, value bounds, the output check.

Every service listens on loopback only; every load loop is bounded in count and in time.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zmq
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp.recording.reader import read_recording
from cdtsqp.service.client import Client, ServiceError
from cdtsqp.service.protocol import MAX_TIME_S, WORKSPACE_M, Status
from cdtsqp.scenario.spec import Target
from cdtsqp.service.session import MAX_EVENTS, Session
import test_service
from test_service import LOOPBACK, TRAY, hello_of, inputs, reference

served, threaded, tray = test_service.served, test_service.threaded, test_service.tray  # the same fixtures

CYCLES, TICK_SESSIONS, TICKS_EACH = 3000, 40, 500  # 3000 hello/bye cycles, 40 × 500 = 20 000 ticks


def anon_rss_mb(pid: int) -> float:
    """Anonymous resident memory of ``pid`` [MB] (RssAnon of /proc/PID/status: the heap, Python's
    objects, the Rerun SDK's buffers — where a leak shows); 0 if it has exited. Not VmRSS: that
    also counts the pages of shared libraries mapped from the page cache, which depend on what the
    machine read lately (the same process measured 256 MB in one venv and 308 MB in a fresh one)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("RssAnon:"):
                return int(line.split()[1]) / 1024
    except (FileNotFoundError, ProcessLookupError):
        pass
    return 0.0


def children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except FileNotFoundError:
            pass
    return out


class Sampler(threading.Thread):
    """Peak anonymous RSS (:func:`anon_rss_mb`) of the service and the sum over its children (the
    recording worker(s) and the multiprocessing resource tracker), sampled every 0.1 s."""

    def __init__(self, pid: int):
        super().__init__(daemon=True)
        self.pid, self.done = pid, threading.Event()
        self.service = self.workers = 0.0

    def sample(self) -> tuple[float, float]:
        return anon_rss_mb(self.pid), sum(anon_rss_mb(c) for c in children(self.pid))

    def run(self) -> None:
        while not self.done.wait(0.1):
            s, w = self.sample()
            self.service, self.workers = max(self.service, s), max(self.workers, w)


def _request(sock: zmq.Socket, msg: dict) -> dict:
    sock.send(msgpack.packb(msg))
    assert sock.poll(20_000), f"no reply to {msg['type']}"
    return msgpack.unpackb(sock.recv())


def test_3000_hello_bye_cycles_and_20000_ticks_keep_memory_bounded(served, tray, tmp_path):
    svc = served("--controller", "cf-pinv", "--quiet", "--hello-rate", "100000", "--hello-burst", "100000")
    pid = svc.proc.pid
    out = tmp_path / "svc"
    sock = zmq.Context.instance().socket(zmq.DEALER)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(svc.endpoint)
    name, joints = hello_of(tray)
    hello = {"type": "hello", "version": 1, "robot": name, "joint_names": list(joints)}
    qs = inputs(tray, 11, TICKS_EACH)
    deadline = time.monotonic() + 80

    def ticked_session(t0: float) -> tuple[str, str]:
        w = _request(sock, hello)
        assert w["status"] == Status.OK, w
        for k, q in enumerate(qs):
            r = _request(sock, {"type": "tick", "session": w["session"], "seq": k, "t": t0 + k * tray.dt,
                                "q": q.tolist()})
            assert r["status"] == Status.OK, r
        g = _request(sock, {"type": "bye", "session": w["session"]})
        assert g["ticks"] == TICKS_EACH and g["recording"] == w["recording"]
        return w["session"], g["recording"]

    def wait_written(n: int) -> None:
        while len(list(out.glob("*.rrd"))) < n:
            assert time.monotonic() < deadline, f"{len(list(out.glob('*.rrd')))} of {n} recordings written in time"
            time.sleep(0.1)

    # warm up: the worker loads the model and the first recording's caches; t near the bound
    near_bound = ticked_session(MAX_TIME_S - 10.0)
    wait_written(1)
    time.sleep(0.5)
    sampler = Sampler(pid)
    base_service, base_workers = sampler.sample()
    sampler.start()
    try:
        cycles_t0 = time.monotonic()
        for i in range(CYCLES):  # zero-tick sessions: no file, nothing kept
            w = _request(sock, hello)
            assert w["status"] == Status.OK, w
            g = _request(sock, {"type": "bye", "session": w["session"]})
            assert g["ticks"] == 0 and g["recording"] is None, g
            assert time.monotonic() < deadline, f"only {i} cycles in time"
        cycles_s = time.monotonic() - cycles_t0
        after_cycles, _ = sampler.sample()
        for j in range(TICK_SESSIONS):  # 20 000 ticks, 40 recordings (the writer recycles its worker)
            ticked_session(j * 10.0)
            assert time.monotonic() < deadline, f"only {j} ticked sessions in time"
        wait_written(1 + TICK_SESSIONS)
        time.sleep(0.5)
        end_service, end_workers = sampler.sample()
    finally:
        sampler.done.set()
        sampler.join()
        sock.close()
    assert svc.stop() == 0
    files = sorted(out.glob("*.rrd"))
    assert len(files) == 1 + TICK_SESSIONS, f"{len(files)} files: a zero-tick session wrote one"
    assert not list(out.glob("*.part"))
    log = read_recording(Path(near_bound[1]))
    assert log.ticks == TICKS_EACH and log.t[-1] == pytest.approx(MAX_TIME_S - 10.0 + (TICKS_EACH - 1) * tray.dt)
    figures = (f"service anonymous RSS {base_service:.0f} MB after warm-up, {after_cycles:.0f} MB after {CYCLES} "
               f"hello/bye cycles ({cycles_s:.1f} s), {end_service:.0f} MB after {TICK_SESSIONS * TICKS_EACH} ticks, "
               f"peak {sampler.service:.0f} MB; worker processes {base_workers:.0f} MB after warm-up, "
               f"{end_workers:.0f} MB at the end, peak {sampler.workers:.0f} MB")
    print(figures)
    # before: 3000 cycles took the service 0.33 → 2.5 GB and the worker to 6.1 GB (issue 12)
    assert sampler.service - base_service < 60, figures
    assert end_workers < 200 and sampler.workers < 400, figures  # (≈ 115 MB, two of them ≈ 220 while handing over)


def test_sessions_per_client_and_hello_rate_are_limited(threaded, tray):
    name, joints = hello_of(tray)
    svc = threaded(max_sessions_per_client=2)
    cs = [Client(svc.endpoint) for _ in range(3)]
    cs[0].hello(name, joints), cs[1].hello(name, joints)
    with pytest.raises(ServiceError) as exc:  # three sockets, one peer address (127.0.0.1)
        cs[2].hello(name, joints)
    assert exc.value.status == Status.CLIENT_LIMIT and "per client" in str(exc.value)
    cs[0].bye()
    cs[2].hello(name, joints)  # a freed slot is this client's again
    for c in cs:
        c.__exit__()

    svc = threaded(hello_rate=2.0, hello_burst=3)
    with Client(svc.endpoint) as c:
        for _ in range(3):
            c.hello(name, joints)
            c.bye()
        for _ in range(2):  # refused hellos count too: nothing to gain by retrying at once
            with pytest.raises(ServiceError) as exc:
                c.hello(name, joints)
            assert exc.value.status == Status.RATE_LIMITED and "retry in" in str(exc.value)
        time.sleep(0.6)  # 2 hellos/s: one more after 0.5 s
        c.hello(name, joints)
        c.bye()
    assert svc._counts.errors == {"RATE_LIMITED": 2}


def test_a_token_is_required_when_configured(threaded, tray, tmp_path):
    name, joints = hello_of(tray)
    svc = threaded(token="correct horse battery")
    with Client(svc.endpoint) as c:
        for token, why in [(None, "missing"), ("correct horse battery!", "does not match"), ("", "does not match")]:
            with pytest.raises(ServiceError) as exc:
                c.hello(name, joints, token=token)
            assert exc.value.status == Status.UNAUTHORIZED and why in str(exc.value)
        c.hello(name, joints, token="correct horse battery")
    runner = CliRunner()
    short = tmp_path / "short"
    short.write_text("abc\n")
    for path, what in [(tmp_path / "missing", "missing"), (short, "8 to 256 characters")]:
        r = runner.invoke(app, ["serve", str(TRAY), "--bind", LOOPBACK, "--allow-remote", "--token-file", str(path),
                                "--output", str(tmp_path / "svc")])
        assert r.exit_code == 2 and "--token-file" in r.output and str(path.name) in r.output, r.output


def test_token_file_with_a_served_subprocess(served, tray, tmp_path):
    f = tmp_path / "token"
    f.write_text("s3cret-0123456789\n")
    svc = served("--quiet", "--allow-remote", "--token-file", str(f))
    name, joints = hello_of(tray)
    with Client(svc.endpoint, timeout=10) as c:
        with pytest.raises(ServiceError) as exc:
            c.hello(name, joints)
        assert exc.value.status == Status.UNAUTHORIZED
        c.hello(name, joints, token="s3cret-0123456789")  # the file's text, whitespace stripped
        c.tick(tray.theta0, 0.0)
    assert svc.stop() == 0


def test_non_finite_and_out_of_range_values_have_their_codes(threaded, tray):
    svc = threaded()
    nan, q0 = math.nan, tray.theta0.tolist()
    with Client(svc.endpoint) as c:
        c.hello(*hello_of(tray))
        first = c.tick(tray.theta0, 0.0)
        for targets, code in [
                ({"hands_apart": {"distance": nan}}, Status.NON_FINITE),  # was BAD_MESSAGE (12)
                ({"mirrored": {"quaternion": [nan, 0, 0, 1]}}, Status.NON_FINITE),
                ({"tray_pose": {"position": [0, math.inf, 0], "rpy": [0, 0, 0]}}, Status.NON_FINITE),
                ({"hands_apart": {"distance": 1e300}}, Status.OUT_OF_RANGE),  # was acked as [inf]
                ({"tray_pose": {"position": [1e300, 0, 0], "rpy": [0, 0, 0]}}, Status.OUT_OF_RANGE),
                ({"tray_pose": {"position": [WORKSPACE_M, 1.0, 0], "rpy": [0, 0, 0]}}, Status.OUT_OF_RANGE),
                ({"tray_pose": {"position": [0, 0, 0], "rpy": [0, 1e300, 0]}}, Status.OUT_OF_RANGE),
                ({"hands_apart": {"distance": 11.0}}, Status.OUT_OF_RANGE)]:
            with pytest.raises(ServiceError) as exc:
                c.set_targets(targets)
            assert exc.value.status == code, (targets, exc.value)
            r = c.request({"type": "tick", "session": c.session, "seq": c.seq + 1, "t": 0.0, "q": q0,
                           "targets": targets})
            assert r["status"] == code, (targets, r)
        for t in (5e14, -5e14, MAX_TIME_S * 1.000001):  # the recording's int64 ns time column
            r = c.request({"type": "tick", "session": c.session, "seq": c.seq + 1, "t": t, "q": q0})
            assert r["status"] == Status.OUT_OF_RANGE and "1e+09" in r["error"], r
        # nothing was applied: the next tick is the controller's law on the spec's targets
        again = c.tick(tray.theta0, MAX_TIME_S)
        want = reference(tray, "cf-pinv", np.array([tray.theta0, tray.theta0]))
        assert first.status == again.status == Status.OK and np.array_equal(np.array([first.qdot, again.qdot]), want)
        assert np.allclose(c.set_targets({"hands_apart": {"distance": WORKSPACE_M}})["hands_apart"], [100.0])


def test_the_event_list_of_a_session_is_bounded(tray):
    s = Session("ev", tray, "cf-pinv", Path("unused.rrd"), 10**6, 0.0)
    for _ in range(MAX_EVENTS + 500):
        s.set_targets({}, 0.0)  # each records a "targets changed" event
    assert len(s.log.events) == MAX_EVENTS
    assert s.close() == []  # no tick: nothing to write
    s = Session("ev", tray, "cf-pinv", Path("unused.rrd"), 10**6, 0.0)
    from cdtsqp.service.protocol import Tick
    s.tick(Tick(type="tick", session="ev", seq=0, t=0.0, q=tray.theta0.tolist()), 0.0)
    for _ in range(MAX_EVENTS + 7):
        s.set_targets({}, 0.0)
    ((log, _),) = s.close()
    assert len(log.events) == MAX_EVENTS + 1 and log.events[-1].text.startswith("7 more events")
    assert len(log._t) == 1  # the compact copy: its rows only


def test_a_target_streamed_every_tick_is_one_event_per_run(tray):
    """A target streamed with every tick records two events (its first tick, and the run of ticks
    when it ends), not one per tick: the session's bounded event list keeps room for warnings."""
    from cdtsqp.service.protocol import Tick
    s = Session("st", tray, "cf-pinv", Path("unused.rrd"), 10**6, 0.0)
    base = next(t for t in tray.spec.tasks if t.name == "tray_pose").target
    q = tray.theta0.tolist()
    for k in range(60):
        targets = {"tray_pose": Target(position=[base.position[0], base.position[1] + 1e-4 * k, base.position[2]],
                                       rpy=list(base.rpy))} if k < 50 else None
        s.tick(Tick(type="tick", session="st", seq=k, t=k * tray.dt, q=q, targets=targets), 0.0)
    s.set_targets({"tray_pose": Target(position=list(base.position), rpy=list(base.rpy))}, 0.0)
    ((log, _),) = s.close()
    texts = [(e.tick, e.text) for e in log.events]
    assert texts == [(0, "targets changed: tray_pose"),
                     (49, "targets changed on every tick from 0 to 49: tray_pose"),
                     (60, "targets changed: tray_pose")], texts


def test_serve_refuses_an_unusable_output_at_start(tmp_path):
    runner = CliRunner()
    f = tmp_path / "a-file.rrd"
    f.write_text("not a folder")
    for out, what in [(f, "which is a file"), (f / "sub", "writable directory")]:
        t0 = time.monotonic()
        r = runner.invoke(app, ["serve", str(TRAY), "--bind", LOOPBACK, "--output", str(out)])
        assert r.exit_code == 2 and "--output" in r.output and what in r.output and str(out) in r.output, r.output
        assert "Traceback" not in r.output and time.monotonic() - t0 < 30
    assert f.read_text() == "not a folder"
