"""The service's transports beside ZeroMQ's tcp://: udp:// (loopback datagrams) and ipc://.

The same protocol on every transport: the same replies (q̇ bit for bit against the in-process
ControlStep), the same error codes for bad frames, and the loopback rule (udp:// only on loopback).
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from cdtsqp.cli.main import app
from cdtsqp.errors import InputError
from cdtsqp.run.runner import run
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.service.bridge import run_via
from cdtsqp.service.client import Client, ServiceError
from cdtsqp.service.host import is_loopback
from cdtsqp.service.protocol import Status, decode, encode
from cdtsqp.service.server import Service, ServiceConfig
from cdtsqp.service.transport import parse_udp

ROOT = Path(__file__).resolve().parents[1]
TRAY = ROOT / "tasks" / "nao_tray.yaml"
TIMINGS = {"tick_us_median", "tick_us_p99", "solve_us_median", "solve_us_p99"}


@pytest.fixture(scope="module")
def short_tray(tmp_path_factory):
    """nao_tray for 0.25 s (50 ticks): a run through the service is quick."""
    tmp = tmp_path_factory.mktemp("udp")
    data = yaml.safe_load(TRAY.read_text())
    data.update(duration=0.25, output=str(tmp / "logs"))
    (tmp / "tray.yaml").write_text(yaml.safe_dump(data))
    return load_scenario(tmp / "tray.yaml")


@pytest.fixture
def serving(short_tray, tmp_path):
    started = []

    def start(bind: str, **kw) -> Service:
        svc = Service(short_tray, ServiceConfig(bind=bind, record=False, **kw))
        th = threading.Thread(target=svc.serve, kwargs={"handle_signals": False}, daemon=True)
        th.start()
        started.append((svc, th))
        return svc

    yield start
    for svc, th in started:
        svc.stop()
        th.join(30)


@pytest.mark.parametrize("scheme", ["udp", "udp6", "ipc"])
def test_every_transport_runs_the_in_process_controller(serving, short_tray, tmp_path, scheme):
    bind = {"udp": "udp://127.0.0.1:*", "udp6": "udp://[::1]:*", "ipc": f"ipc://{tmp_path}/serve.sock"}[scheme]
    if scheme == "udp6" and not socket.has_ipv6:
        pytest.skip("no IPv6")
    svc = serving(bind)
    assert svc.endpoint.startswith(bind.split("*")[0].rstrip(":")) and "*" not in svc.endpoint
    a, b = run(short_tray, "qp-sri"), run_via(short_tray, "qp-sri", svc.endpoint)
    assert b.stopped is None and b.log.ticks == a.log.ticks == short_tray.ticks
    for col in ("q", "qdot", "err", "x_a", "x_r"):
        assert np.array_equal(getattr(a.log, col), getattr(b.log, col)), col


def test_udp_answers_bad_datagrams_with_their_codes(serving):
    svc = serving("udp://127.0.0.1:*", max_frame=512)
    host, port = svc.endpoint[len("udp://"):].rsplit(":", 1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(5)
    sock.connect((host, int(port)))

    def ask(data: bytes) -> dict:
        sock.send(data)
        return decode(sock.recv(65536))

    try:
        assert ask(b"\x93\xff garbage")["status"] == Status.BAD_FRAME
        assert ask(b"")["status"] == Status.BAD_FRAME
        big = ask(os.urandom(3000))  # above max_frame: the true size is named, not the buffer's
        assert big["status"] == Status.FRAME_TOO_LARGE and "3000 bytes" in big["error"]
        assert ask(encode({"type": "tick", "session": "nope", "seq": 0, "t": 0.0, "q": [0.0] * 10}))["status"] \
            == Status.UNKNOWN_SESSION
        assert ask(encode({"type": "bogus", "ref": 5})) == {
            "type": "error", "status": Status.UNKNOWN_TYPE, "request": "bogus", "session": None, "seq": None, "ref": 5,
            "error": "'type' one of hello, tick, set_targets, bye, got 'bogus'"}
    finally:
        sock.close()
    with Client(svc.endpoint, timeout=5) as c:  # a session from another address, after the errors
        c.hello("nao_h25", ["LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw",
                            "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw"])
        with pytest.raises(ServiceError) as exc:
            c.tick(np.zeros(3), 0.0)
        assert exc.value.status == Status.BAD_LENGTH


def test_udp_is_loopback_only_and_endpoints_are_checked(short_tray):
    assert is_loopback("udp://127.0.0.1:5555") and is_loopback("udp://[::1]:1") and not is_loopback("udp://0.0.0.0:1")
    with pytest.raises(InputError, match="loopback"):  # even with --allow-remote: a datagram has no connection
        Service(short_tray, ServiceConfig(bind="udp://0.0.0.0:*", allow_remote=True, record=False))
    for bad in ("udp://127.0.0.1", "udp://127.0.0.1:0", "udp://127.0.0.1:70000", "udp://127.0.0.1:x", "udp://host:1"):
        with pytest.raises(InputError, match="udp://HOST:PORT"):
            parse_udp(bad)
        with pytest.raises(ServiceError, match="not an endpoint"):
            Client(bad)
    r = CliRunner().invoke(app, ["serve", str(TRAY), "--bind", "udp://0.0.0.0:5555", "--allow-remote", "--no-log"])
    assert r.exit_code == 2 and "loopback" in r.output


def test_udp_client_without_a_service_fails_fast():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # a port nothing listens on
    t0 = time.monotonic()
    with pytest.raises(ServiceError, match="nothing listens|no reply"):
        Client(f"udp://127.0.0.1:{port}", timeout=3).hello("nao_h25", [])
    assert time.monotonic() - t0 < 2.9  # the kernel's refusal, not the timeout


def test_cli_serves_udp_and_runs_via_it(short_tray, tmp_path):
    """`cdtsqp serve --bind udp://127.0.0.1:*` in a subprocess; `cdtsqp run --via` that endpoint
    gives the in-process run's summary; a bad udp --via is exit 2 naming the option."""
    import selectors
    import signal
    import subprocess
    import sys

    spec = short_tray.path
    proc = subprocess.Popen([sys.executable, "-c", "from cdtsqp.cli.main import app; app()", "serve", str(spec),
                             "--bind", "udp://127.0.0.1:*", "--no-log", "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        assert sel.select(timeout=60), proc.stderr.read() if proc.poll() is not None else "no start line"
        line = proc.stdout.readline()
        assert line.startswith("listening on udp://127.0.0.1:"), line
        endpoint = line.split()[2]
        cli = CliRunner()
        args = ["run", str(spec), "-c", "qp-sri", "--no-log", "--json"]
        via, local = cli.invoke(app, args + ["--via", endpoint]), cli.invoke(app, args)
        assert via.exit_code == 0 and local.exit_code == 0, via.output + local.output
        for x, y in zip(json.loads(via.stdout)["runs"], json.loads(local.stdout)["runs"]):
            sx, sy = ({k: v for k, v in r["summary"].items() if k not in TIMINGS} for r in (x, y))
            assert sx == sy
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(60) == 0
    r = CliRunner().invoke(app, ["run", str(spec), "-c", "qp-sri", "--no-log", "--via", "udp://127.0.0.1"])
    assert r.exit_code == 2 and "--via" in r.output


def test_udp_clients_are_their_address_for_the_limits(serving, short_tray):
    """Two UDP sockets of this machine are one client (127.0.0.1): the per-client session limit holds."""
    svc = serving("udp://127.0.0.1:*", max_sessions_per_client=1)
    a, b = Client(svc.endpoint, timeout=5), Client(svc.endpoint, timeout=5)
    try:
        a.hello(short_tray.robot.name, short_tray.robot.joint_names)
        with pytest.raises(ServiceError) as exc:
            b.hello(short_tray.robot.name, short_tray.robot.joint_names)
        assert exc.value.status == Status.CLIENT_LIMIT
        a.bye()
        b.hello(short_tray.robot.name, short_tray.robot.joint_names)  # the slot is free again
        assert b.set_targets({"hands_apart": {"distance": 0.25}})["hands_apart"][0] == pytest.approx(0.0625)
    finally:
        a.close(), b.close()
