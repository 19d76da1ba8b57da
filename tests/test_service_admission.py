"""Admission (cdtsqp/service/admission.py): the per-client hello bucket, session count and token,
without a socket (the served limits are in test_service_limits.py)."""

import pytest

from cdtsqp.service.admission import Admission
from cdtsqp.service.protocol import Status
from cdtsqp.service.session import Refused


def refused(fn, *args) -> Status | None:
    try:
        fn(*args)
    except Refused as exc:
        return exc.status
    return None


def test_a_burst_then_the_rate_then_refilled():
    adm = Admission(rate=2.0, burst=3, per_client=10, token=None)
    assert [refused(adm.take_hello, b"a", 0.0) for _ in range(4)] == [None, None, None, Status.RATE_LIMITED]
    assert refused(adm.take_hello, b"b", 0.0) is None  # another client has its own bucket
    assert refused(adm.take_hello, b"a", 0.4) is Status.RATE_LIMITED  # 0.8 of a hello refilled
    assert refused(adm.take_hello, b"a", 0.5) is None  # one whole hello at 2 per second
    assert refused(adm.take_hello, b"a", 0.5) is Status.RATE_LIMITED
    assert [refused(adm.take_hello, b"a", 100.0) for _ in range(4)][-1] is Status.RATE_LIMITED  # never above burst


def test_sessions_per_client_and_forgetting_idle_clients():
    adm = Admission(rate=10.0, burst=2, per_client=2, token=None)
    for _ in range(2):
        adm.check_room(b"a", 0.0)
        adm.opened(b"a", 0.0)
    assert refused(adm.check_room, b"a", 0.0) is Status.CLIENT_LIMIT
    assert refused(adm.check_room, b"b", 0.0) is None
    adm.closed(b"a")
    assert refused(adm.check_room, b"a", 0.0) is None
    adm.forget_idle(10.0)
    assert len(adm) == 1  # a still holds a session; b holds none and its bucket is full
    adm.closed(b"a")
    adm.take_hello(b"a", 10.0)
    adm.forget_idle(10.1)  # not yet: a whole bucket (2 hellos at 10/s) takes 0.2 s
    assert len(adm) == 1
    adm.forget_idle(10.25)
    assert len(adm) == 0


@pytest.mark.parametrize("token, sent, status", [
    (None, None, None), (None, "x", None), ("s3cret", "s3cret", None),
    ("s3cret", None, Status.UNAUTHORIZED), ("s3cret", "s3cre", Status.UNAUTHORIZED), ("é", "é", None)])
def test_token(token, sent, status):
    assert refused(Admission(1.0, 1, 1, token).check_token, sent) is status
