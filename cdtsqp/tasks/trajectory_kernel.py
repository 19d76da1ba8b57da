"""The per-tick form of a reference: h_des(t), ḣ_des(t) and their invariant maps in one compiled
call, written into a level kernel's input arrays (docs/design.md §4.1).

:func:`pack` turns a reference of tasks/trajectory.py into one flat row; :func:`track_into`
(called by the level kernel itself, inside its one compiled call) evaluates it at t exactly as
``ref.at(t)`` does (``tests/test_trajectory.py`` checks the two agree) and writes
``H⁻(h_des) C`` and ``H⁻(ḣ_des) C`` (pose, orientation) or the coefficients and their rate
(translation, distance) where :class:`~cdtsqp.tasks.kernel.LevelKernel` reads them.
"""

from __future__ import annotations

import math

import numpy as np

from cdtsqp.jit import njit
from cdtsqp.tasks.trajectory import Circle, Held, Shifted, Waypoints

KIND = {"pose": 0, "orientation": 1, "translation": 2, "distance": 3}
WAYPOINTS, CIRCLE, HELD = 0, 1, 2  # shapes
TIMING = {"quintic": 0, "linear": 1}


HEADER = 8  # a packed row: [active, kind, shape, timing, rows, t0 [s], W, invariant], then the arrays


def pack(ref, invariant: bool) -> np.ndarray | None:
    """A reference as one flat row (None for a kind of reference this module does not know):
    the header, then ``times`` (W), ``values`` (W × 8), ``steps`` (max(W − 1, 1) × 8) and the
    circle's center, a, b (3 each), radius, ω, rotation (4); ``invariant``: the task reads
    invariant maps (pose, orientation), else coefficients."""
    t0 = 0.0
    while isinstance(ref, Shifted):
        t0 += ref.t0
        ref = ref.ref
    circle = np.zeros(16)
    if isinstance(ref, Waypoints):
        m = ref.values.shape[1]
        values = np.zeros((len(ref.times), 8))
        values[:, :m] = ref.values
        steps = np.zeros((max(len(ref._steps), 1), 8))
        for i, st in enumerate(ref._steps):
            steps[i, :len(st)] = st
        head, times = (KIND[ref.kind], WAYPOINTS, TIMING[ref.timing], m), ref.times
    elif isinstance(ref, Circle):
        m = 8 if ref.kind == "pose" else 4
        circle[:3], circle[3:6], circle[6:9] = ref.center, ref.a, ref.b
        circle[9], circle[10] = ref.radius, ref.omega
        if ref.rotation is not None:
            circle[11:15] = ref.rotation
        head, times, values, steps = (KIND[ref.kind], CIRCLE, 0, m), np.zeros(1), np.zeros((1, 8)), np.zeros((1, 8))
    elif isinstance(ref, Held) and ref.kind in KIND:
        m = ref.h.size
        values, steps = np.zeros((1, 8)), np.zeros((1, 8))
        values[0, :m], steps[0, :m] = ref.h, ref.rate
        head, times = (KIND[ref.kind], HELD, 0, m), np.zeros(1)
    else:
        return None
    W = len(times)
    return np.concatenate([[1.0, *head, t0, W, float(invariant)], times, values.ravel(), steps.ravel(), circle])


@njit(cache=True, nogil=True, inline="always")
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True, nogil=True, inline="always")
def _qexp(s, u1, u2, u3):
    """exp(s u) for a pure u = (0, u1, u2, u3), as ``cdtsqp.dq.qexp``."""
    v1, v2, v3 = s * u1, s * u2, s * u3
    a = math.sqrt(v1 * v1 + v2 * v2 + v3 * v3)
    k = math.sin(a) / a if a > 1e-8 else 1.0 - a * a / 6.0
    return math.cos(a), k * v1, k * v2, k * v3


@njit(cache=True, nogil=True)
def evaluate(t, row, h, hd):
    """h_des(t) and ḣ_des(t) of the packed ``row`` into ``h``, ``hd`` (8,; the first ``rows``
    used), as ``ref.at(t)``."""
    kind, shape, timing, m = int(row[1]), int(row[2]), int(row[3]), int(row[4])
    t = t - row[5]
    W = int(row[6])
    o = HEADER
    times = row[o:o + W]
    values = row[o + W:o + 9 * W].reshape(W, 8)
    S = max(W - 1, 1)
    steps = row[o + 9 * W:o + 9 * W + 8 * S].reshape(S, 8)
    circle = row[o + 9 * W + 8 * S:o + 9 * W + 8 * S + 16]
    for i in range(8):
        h[i] = 0.0
        hd[i] = 0.0
    if shape == HELD:
        for i in range(m):
            h[i] = values[0, i]
            hd[i] = steps[0, i]
        return
    if shape == CIRCLE:
        c, s = math.cos(circle[10] * t), math.sin(circle[10] * t)
        rho, w = circle[9], circle[9] * circle[10]
        p = np.empty(3)
        v = np.empty(3)
        for i in range(3):
            p[i] = circle[i] + rho * (c * circle[3 + i] + s * circle[6 + i])
            v[i] = w * (-s * circle[3 + i] + c * circle[6 + i])
        if kind == 2:
            for i in range(3):
                h[1 + i] = p[i]
                hd[1 + i] = v[i]
            return
        r0, r1, r2, r3 = circle[11], circle[12], circle[13], circle[14]
        d = _qmul(0.0, p[0], p[1], p[2], r0, r1, r2, r3)
        e = _qmul(0.0, v[0], v[1], v[2], r0, r1, r2, r3)
        h[0], h[1], h[2], h[3] = r0, r1, r2, r3
        for i in range(4):
            h[4 + i] = 0.5 * d[i]
            hd[4 + i] = 0.5 * e[i]
        return
    if W == 1 or t <= times[0] or t >= times[W - 1]:
        j = 0 if (W == 1 or t <= times[0]) else W - 1
        for i in range(m):
            h[i] = values[j, i]
        return
    j = np.searchsorted(times, t, side="right") - 1
    span = times[j + 1] - times[j]
    tau = (t - times[j]) / span
    if timing == 1:
        s, ds = tau, 1.0
    else:
        t2 = tau * tau
        s, ds = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - 2.0 * tau + t2)
    sdot = ds / span
    a, st = values[j], steps[j]
    if kind == 2:
        for i in range(4):
            h[i] = a[i] + s * st[i]
            hd[i] = sdot * st[i]
    elif kind == 3:
        d = math.sqrt(a[0]) + s * st[0]
        h[0] = d * d
        hd[0] = 2.0 * d * sdot * st[0]
    elif kind == 1:
        r = _qexp(s, st[1], st[2], st[3])
        q = _qmul(a[0], a[1], a[2], a[3], r[0], r[1], r[2], r[3])
        g = _qmul(q[0], q[1], q[2], q[3], 0.0, st[1], st[2], st[3])
        for i in range(4):
            h[i] = q[i]
            hd[i] = sdot * g[i]
    else:  # pose: y = exp(sL) = r + ε ½ s p r, dy/ds = u r + ε ½ (p r + s p u r); h = a y, ḣ = ṡ a dy/ds
        u1, u2, u3 = st[1], st[2], st[3]
        p1, p2, p3 = 2.0 * st[5], 2.0 * st[6], 2.0 * st[7]
        r = _qexp(s, u1, u2, u3)
        ur = _qmul(0.0, u1, u2, u3, r[0], r[1], r[2], r[3])
        pr = _qmul(0.0, p1, p2, p3, r[0], r[1], r[2], r[3])
        pur = _qmul(0.0, p1, p2, p3, ur[0], ur[1], ur[2], ur[3])
        yd = (0.5 * s * pr[0], 0.5 * s * pr[1], 0.5 * s * pr[2], 0.5 * s * pr[3])
        dyd = (0.5 * (pr[0] + s * pur[0]), 0.5 * (pr[1] + s * pur[1]), 0.5 * (pr[2] + s * pur[2]),
               0.5 * (pr[3] + s * pur[3]))
        P = _qmul(a[0], a[1], a[2], a[3], r[0], r[1], r[2], r[3])
        D1 = _qmul(a[0], a[1], a[2], a[3], yd[0], yd[1], yd[2], yd[3])
        D2 = _qmul(a[4], a[5], a[6], a[7], r[0], r[1], r[2], r[3])
        dP = _qmul(a[0], a[1], a[2], a[3], ur[0], ur[1], ur[2], ur[3])
        dD1 = _qmul(a[0], a[1], a[2], a[3], dyd[0], dyd[1], dyd[2], dyd[3])
        dD2 = _qmul(a[4], a[5], a[6], a[7], ur[0], ur[1], ur[2], ur[3])
        for i in range(4):
            h[i] = P[i]
            h[4 + i] = D1[i] + D2[i]
            hd[i] = sdot * dP[i]
            hd[4 + i] = sdot * (dD1[i] + dD2[i])


@njit(cache=True, nogil=True, inline="always")
def _hminus_c(q, o, M, k, r0, c0):
    """M[k, r0:r0+4, c0:c0+4] = H⁻₄(q[o:o+4]) C4: vec(y* q) = H⁻(q) C vec(y) on one block."""
    w, x, y, z = q[o], q[o + 1], q[o + 2], q[o + 3]
    M[k, r0, c0], M[k, r0, c0 + 1], M[k, r0, c0 + 2], M[k, r0, c0 + 3] = w, x, y, z
    M[k, r0 + 1, c0], M[k, r0 + 1, c0 + 1], M[k, r0 + 1, c0 + 2], M[k, r0 + 1, c0 + 3] = x, -w, -z, y
    M[k, r0 + 2, c0], M[k, r0 + 2, c0 + 1], M[k, r0 + 2, c0 + 2], M[k, r0 + 2, c0 + 3] = y, z, -w, -x
    M[k, r0 + 3, c0], M[k, r0 + 3, c0 + 1], M[k, r0 + 3, c0 + 2], M[k, r0 + 3, c0 + 3] = z, -y, x, -w


@njit(cache=True, nogil=True)
def invariant_map_into(q, M, k, m):
    """``M[k, :m, :m] = H⁻(q) C`` for a dual quaternion (m = 8) or a quaternion (m = 4)."""
    _hminus_c(q, 0, M, k, 0, 0)
    if m == 8:
        _hminus_c(q, 4, M, k, 4, 0)
        _hminus_c(q, 0, M, k, 4, 4)
        for i in range(4):
            for j in range(4, 8):
                M[k, i, j] = 0.0


@njit(cache=True, nogil=True)
def track_into(t, row, k, to, ff, NC, NCd, tgt, rate, h, hd):
    """Evaluate the packed reference ``row`` at t [s] and write it for task k of a level kernel:
    its invariant maps (row[7]) or its coefficients at ``tgt[to:]``, and with ``ff`` its rate."""
    evaluate(t, row, h, hd)
    m = int(row[4])
    if row[7] != 0.0:
        invariant_map_into(h, NC, k, m)
        if ff:
            invariant_map_into(hd, NCd, k, m)
    else:
        for i in range(m):
            tgt[to + i] = h[i]
            if ff:
                rate[to + i] = hd[i]
