"""Signed distances between the primitive shapes of collision bodies, with their closest points.

Every function returns the signed distance ``d`` [m] (negative when the shapes overlap) and the
unit normal ``n`` along which it grows: for two bodies A, B with closest points ``c_A, c_B``,
``ḋ = nᵀ (ċ_A − ċ_B)`` where ``ċ`` is the velocity of the *material* point of the body at the
closest point (the closest points are minimisers, so their own motion along the shapes does not
change d to first order: Danskin's theorem). That is what makes the velocity-damper rows of
cdtsqp/limits/damper.py exact (docs/design.md §5.7).

Shapes: a capsule is a segment ``[p, q]`` with a radius (a sphere is a capsule with ``p = q``),
a plane is ``nᵀx = o`` with the free side ``nᵀx > o``, a box is axis-aligned in its own frame,
given by its centre, rotation and half sizes. All compiled (numba): one call evaluates every pair
of a constraint.
"""

from __future__ import annotations

import numpy as np

from cdtsqp.jit import njit

EPS = 1e-12  # squared length below which a segment is a point  [m²]


@njit(cache=True, nogil=True, inline="always")
def _clamp01(x: float) -> float:
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


@njit(cache=True, nogil=True, inline="always")
def segment_params(d1x, d1y, d1z, d2x, d2y, d2z, rx, ry, rz) -> tuple[float, float]:
    """Parameters ``(s, t)`` ∈ [0, 1]² of the closest points ``p1 + s d1`` and ``p2 + t d2`` of two
    segments, given ``d1 = q1 − p1``, ``d2 = q2 − p2`` and ``r = p1 − p2`` (Ericson, *Real-Time
    Collision Detection* §5.1.9); scalars, so the compiled loops allocate nothing."""
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    if a <= EPS and e <= EPS:
        return 0.0, 0.0
    if a <= EPS:
        return 0.0, _clamp01(f / e)
    c = d1x * rx + d1y * ry + d1z * rz
    if e <= EPS:
        return _clamp01(-c / a), 0.0
    b = d1x * d2x + d1y * d2y + d1z * d2z
    denom = a * e - b * b
    s = _clamp01((b * f - c * e) / denom) if denom > 1e-14 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        return _clamp01(-c / a), 0.0
    if t > 1.0:
        return _clamp01((b - c) / a), 1.0
    return s, t


@njit(cache=True, nogil=True)
def segment_segment(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> tuple[float, float]:
    """Parameters ``(s, t)`` ∈ [0, 1]² of the closest points ``p1 + s (q1 − p1)`` and
    ``p2 + t (q2 − p2)`` of two segments (3,) [m]."""
    return segment_params(q1[0] - p1[0], q1[1] - p1[1], q1[2] - p1[2], q2[0] - p2[0], q2[1] - p2[1],
                          q2[2] - p2[2], p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2])


@njit(cache=True, nogil=True)
def capsule_pair_into(P, Q, rad, i: int, j: int, e: int, n, c1, c2) -> float:
    """Signed distance [m] of capsules i and j (rows of P, Q (k, 3) and rad (k,)); writes the unit
    normal from j to i into ``n[e]`` and the closest points on the two axes into ``c1[e]``, ``c2[e]``
    (d = ‖c1 − c2‖ − r_i − r_j). Where the axes cross, the normal is their cross product."""
    d1x, d1y, d1z = Q[i, 0] - P[i, 0], Q[i, 1] - P[i, 1], Q[i, 2] - P[i, 2]
    d2x, d2y, d2z = Q[j, 0] - P[j, 0], Q[j, 1] - P[j, 1], Q[j, 2] - P[j, 2]
    s, t = segment_params(d1x, d1y, d1z, d2x, d2y, d2z, P[i, 0] - P[j, 0], P[i, 1] - P[j, 1], P[i, 2] - P[j, 2])
    ax, ay, az = P[i, 0] + s * d1x, P[i, 1] + s * d1y, P[i, 2] + s * d1z
    bx, by, bz = P[j, 0] + t * d2x, P[j, 1] + t * d2y, P[j, 2] + t * d2z
    vx, vy, vz = ax - bx, ay - by, az - bz
    L = np.sqrt(vx * vx + vy * vy + vz * vz)
    if L <= 1e-12:
        vx, vy, vz = d1y * d2z - d1z * d2y, d1z * d2x - d1x * d2z, d1x * d2y - d1y * d2x
        ln = np.sqrt(vx * vx + vy * vy + vz * vz)
        if ln <= 1e-12:
            vx, vy, vz, ln = 0.0, 0.0, 1.0, 1.0
    else:
        ln = L
    n[e, 0], n[e, 1], n[e, 2] = vx / ln, vy / ln, vz / ln
    c1[e, 0], c1[e, 1], c1[e, 2] = ax, ay, az
    c2[e, 0], c2[e, 1], c2[e, 2] = bx, by, bz
    return L - rad[i] - rad[j]


@njit(cache=True, nogil=True)
def capsule_capsule(p1, q1, r1: float, p2, q2, r2: float):
    """``(d, n, c1, c2)``: signed distance [m] of two capsules (end points (3,), radii), the unit
    normal from capsule 2 to capsule 1 and the closest points on the two axes."""
    P = np.empty((2, 3))
    Q = np.empty((2, 3))
    P[0], P[1], Q[0], Q[1] = p1, p2, q1, q2
    rad = np.array([r1, r2])
    n, c1, c2 = np.empty((1, 3)), np.empty((1, 3)), np.empty((1, 3))
    d = capsule_pair_into(P, Q, rad, 0, 1, 0, n, c1, c2)
    return d, n[0], c1[0], c2[0]


@njit(cache=True, nogil=True)
def box_sdf(x: np.ndarray, centre: np.ndarray, R: np.ndarray, half: np.ndarray):
    """``(d, n)``: signed distance [m] of the point x to a box (negative inside) and its gradient
    (a unit vector, world axes). The box: ``centre`` (3,), rotation ``R`` (3, 3) whose columns are
    its axes in the world, half sizes ``half`` (3,) [m]."""
    loc = R.T @ (x - centre)
    q = np.abs(loc) - half
    out = np.maximum(q, 0.0)
    lo = np.sqrt(out @ out)
    if lo > 0.0:  # outside: the gradient points from the nearest box point to x
        g = np.sign(loc) * out / lo
        return lo, R @ g
    k = int(np.argmax(q))  # inside (or on the surface): the nearest face
    g = np.zeros(3)
    g[k] = 1.0 if loc[k] >= 0.0 else -1.0
    return q[k], R @ g


@njit(cache=True, nogil=True)
def capsule_box(p, q, r: float, centre, R, half):
    """``(d, n, c)``: signed distance [m] of a capsule to a box, the unit normal (from the box to
    the capsule) and the closest point on the capsule's axis. The box's signed distance is convex,
    so along the axis it is a convex function of the segment parameter: golden-section search to
    ~1e-13 in the parameter, then the gradient at that point. While the axis stays outside the box
    this is the exact derivative; once the axis itself is inside (a penetration deeper than the
    radius) the distance is a min–max of face distances and n is one face's normal: a subgradient,
    which still points out of the box."""
    a, b = 0.0, 1.0
    g = 0.6180339887498949
    x1 = b - g * (b - a)
    x2 = a + g * (b - a)
    f1 = box_sdf(p + x1 * (q - p), centre, R, half)[0]
    f2 = box_sdf(p + x2 * (q - p), centre, R, half)[0]
    for _ in range(64):
        if f1 <= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - g * (b - a)
            f1 = box_sdf(p + x1 * (q - p), centre, R, half)[0]
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + g * (b - a)
            f2 = box_sdf(p + x2 * (q - p), centre, R, half)[0]
    t = 0.5 * (a + b)
    best, bt = box_sdf(p + t * (q - p), centre, R, half)[0], t
    for te in (0.0, 1.0):  # a minimum at an end of the segment
        fe = box_sdf(p + te * (q - p), centre, R, half)[0]
        if fe < best:
            best, bt = fe, te
    c = p + bt * (q - p)
    d, n = box_sdf(c, centre, R, half)
    return d - r, n, c


@njit(cache=True, nogil=True)
def point_plane(x: np.ndarray, n: np.ndarray, offset: float) -> float:
    """Signed distance [m] of x to the plane ``nᵀx = offset`` (n unit; positive on the free side)."""
    return n @ x - offset
