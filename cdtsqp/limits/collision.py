"""Collision avoidance as velocity dampers: capsule against capsule (arm–arm, arm–body) and
capsule against the scene (planes, boxes), docs/design.md §5.7.

Distances are closed form (cdtsqp/limits/distance.py, one compiled call for every pair of a
constraint): for capsules, the segment–segment distance minus both radii. The Jacobian of a
distance is ``nᵀ(ċ_A − ċ_B)`` at the closest points (cdtsqp/limits/bodies.py). Against a plane a
capsule gives two entries, its two end spheres (the distance of a segment to a plane is the
smaller of its ends', which is not smooth where both are equal; both ends bounded is the same
set, with smooth rows).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cdtsqp.jit import njit
from cdtsqp.limits.bodies import BodyKinematics, Capsule, point_rows
from cdtsqp.limits.damper import Damper, DistanceConstraint
from cdtsqp.limits.distance import capsule_box, capsule_pair_into
from cdtsqp.robot.model import Robot


@njit(cache=True, nogil=True)
def _pairs(P, Q, rad, I, J):
    k = I.shape[0]
    d = np.empty(k)
    n = np.empty((k, 3))
    c1 = np.empty((k, 3))
    c2 = np.empty((k, 3))
    for e in range(k):
        d[e] = capsule_pair_into(P, Q, rad, I[e], J[e], e, n, c1, c2)
    return d, n, c1, c2


class CapsulePairs(DistanceConstraint):
    """Every listed pair of robot capsules keeps ``d ≥ d_safe`` [m] (arm–arm, arm–body)."""

    def __init__(self, robot: Robot, name: str, pairs: Sequence[tuple[Capsule, Capsule]], damper: Damper):
        caps = list({c.name: c for pair in pairs for c in pair}.values())
        index = {c.name: k for k, c in enumerate(caps)}
        super().__init__(name, damper, [f"{a.name}|{b.name}" for a, b in pairs])
        self.body = BodyKinematics(robot, caps)
        self.I = np.array([index[a.name] for a, _ in pairs], dtype=np.int64)
        self.J = np.array([index[b.name] for _, b in pairs], dtype=np.int64)

    def evaluate(self, c, theta):
        P, Q, Jt = self.body.update(theta)
        d, n, c1, c2 = _pairs(P, Q, self.body.radius, self.I, self.J)
        return d, (n, c1, c2, Jt)

    def jacobian(self, state, active):
        n, c1, c2, Jt = state
        s = self.body.slot
        return point_rows(n[active], c1[active], s[self.I[active]], c2[active], s[self.J[active]], Jt, self.body.mask)

    def closest_points(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest points (k, 2, 3) on the capsule surfaces in the world [m] and the distances (k,)."""
        d, (n, c1, c2, _) = self.evaluate(None, theta)
        r = self.body.radius
        a = c1 - n * r[self.I][:, None]
        b = c2 + n * r[self.J][:, None]
        return _to_world(self.body, np.stack([a, b], axis=1)), d


@njit(cache=True, nogil=True)
def _scene(P, Q, rad, normals, offsets, centres, rots, halves):
    """Per capsule: 2 entries per plane (end spheres), 1 per box: d, n, point on the axis."""
    k = P.shape[0]
    m = 2 * normals.shape[0] + centres.shape[0]
    d = np.empty(k * m)
    n = np.empty((k * m, 3))
    c = np.empty((k * m, 3))
    e = 0
    for i in range(k):
        for p in range(normals.shape[0]):
            for end in range(2):
                x = P[i] if end == 0 else Q[i]
                d[e] = normals[p] @ x - offsets[p] - rad[i]
                n[e] = normals[p]
                c[e] = x
                e += 1
        for b in range(centres.shape[0]):
            d[e], n[e], c[e] = capsule_box(P[i], Q[i], rad[i], centres[b], rots[b], halves[b])
            e += 1
    return d, n, c


class CapsuleScene(DistanceConstraint):
    """Robot capsules against fixed scene shapes: planes ``nᵀx = o`` (keep to the side ``nᵀx > o``)
    and axis-aligned boxes (keep out), given in the world frame [m]."""

    def __init__(self, robot: Robot, name: str, capsules: Sequence[Capsule], damper: Damper,
                 planes: Sequence[tuple[np.ndarray, float, str]] = (),
                 boxes: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, str]] = ()):
        entries = []
        for cap in capsules:
            entries += [f"{cap.name}{end}|{pl[2]}" for pl in planes for end in (":a", ":b")]
            entries += [f"{cap.name}|{bx[3]}" for bx in boxes]
        super().__init__(name, damper, entries)
        self.body = body = BodyKinematics(robot, list(capsules))
        nrm = [body.to_model(np.asarray(p[0], float) / np.linalg.norm(p[0]), direction=True) for p in planes]
        # nᵀx_w = o with x_w = R_b x + p_b: (R_bᵀ n)ᵀ x = o − nᵀ p_b
        self.normals = np.array(nrm, dtype=float).reshape(-1, 3)
        self.offsets = np.array([float(p[1]) - float(np.dot(np.asarray(p[0], float) / np.linalg.norm(p[0]), body.pb))
                                 for p in planes], dtype=float)
        self.centres = np.array([body.to_model(b[0]) for b in boxes], dtype=float).reshape(-1, 3)
        self.rots = np.array([body.Rb.T @ np.asarray(b[1], float) for b in boxes], dtype=float).reshape(-1, 3, 3)
        self.halves = np.array([b[2] for b in boxes], dtype=float).reshape(-1, 3)
        per = 2 * len(planes) + len(boxes)
        self.slot_of_entry = np.repeat(body.slot, per)
        self._none = np.full(len(entries), -1, dtype=np.int64)

    def evaluate(self, c, theta):
        P, Q, Jt = self.body.update(theta)
        d, n, pts = _scene(P, Q, self.body.radius, self.normals, self.offsets, self.centres, self.rots, self.halves)
        return d, (n, pts, Jt)

    def jacobian(self, state, active):
        n, pts, Jt = state
        return point_rows(n[active], pts[active], self.slot_of_entry[active], pts[active], self._none[active],
                          Jt, self.body.mask)

    def closest_points(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest points (k, 2, 3): on the capsule surface and on the scene shape (world) [m], and d."""
        d, (n, pts, _) = self.evaluate(None, theta)
        r = np.repeat(self.body.radius, 2 * self.normals.shape[0] + self.centres.shape[0])
        a = pts - n * r[:, None]
        b = a - n * d[:, None]
        return _to_world(self.body, np.stack([a, b], axis=1)), d


def _to_world(body: BodyKinematics, x: np.ndarray) -> np.ndarray:
    return x @ body.Rb.T + body.pb
