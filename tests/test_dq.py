"""Property tests of the dual-quaternion algebra (cdtsqp.dq)."""

import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cdtsqp import dq

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
vec3 = arrays(np.float64, 3, elements=finite)
vec8 = arrays(np.float64, 8, elements=finite)
angle = st.floats(-np.pi, np.pi, allow_nan=False)
axis = arrays(np.float64, 3, elements=st.floats(-1, 1)).filter(lambda a: np.linalg.norm(a) > 1e-3)


@st.composite
def poses(draw):
    return dq.from_rt(dq.quat_axis_angle(draw(axis), draw(angle)), draw(vec3))


@given(vec8, vec8, vec8)
def test_product_is_associative_and_matches_hamilton_operators(a, b, c):
    ab = dq.mul(a, b)
    np.testing.assert_allclose(dq.mul(ab, c), dq.mul(a, dq.mul(b, c)), atol=1e-9 * (1 + np.abs(ab).max()) * 1e3)
    np.testing.assert_allclose(dq.hplus8(a) @ b, ab, atol=1e-9)
    np.testing.assert_allclose(dq.hminus8(b) @ a, ab, atol=1e-9)
    np.testing.assert_allclose(dq.hplus4(a[:4]) @ b[:4], dq.qmul(a[:4], b[:4]), atol=1e-9)
    np.testing.assert_allclose(dq.hminus4(b[:4]) @ a[:4], dq.qmul(a[:4], b[:4]), atol=1e-9)


@given(vec8, vec8)
def test_conjugate_reverses_products_and_matches_C8(a, b):
    np.testing.assert_allclose(dq.conj(dq.mul(a, b)), dq.mul(dq.conj(b), dq.conj(a)), atol=1e-9)
    np.testing.assert_allclose(dq.C8 @ a, dq.conj(a))
    np.testing.assert_allclose(dq.C4 @ a[:4], dq.qconj(a[:4]))


def test_quaternion_units():
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    minus_one = np.array([-1.0, 0, 0, 0])
    for u in (i, j, k):
        np.testing.assert_allclose(dq.qmul(u, u), minus_one)
    np.testing.assert_allclose(dq.qmul(dq.qmul(i, j), k), minus_one)


@given(poses(), poses())
def test_unit_norm_is_preserved(x, y):
    assert dq.is_unit(x) and dq.is_unit(dq.mul(x, y)) and dq.is_unit(dq.conj(x))
    np.testing.assert_allclose(dq.norm(dq.mul(x, y)), dq.IDENTITY, atol=1e-9)
    np.testing.assert_allclose(dq.mul(x, dq.conj(x)), dq.IDENTITY, atol=1e-9)


@given(poses(), poses())
def test_pose_composition_matches_homogeneous_matrices(x, y):
    np.testing.assert_allclose(dq.to_matrix(dq.mul(x, y)), dq.to_matrix(x) @ dq.to_matrix(y), atol=1e-9)


@given(poses())
def test_round_trips_matrix_and_se3(x):
    for back in (dq.from_matrix(dq.to_matrix(x)), dq.from_se3(dq.to_se3(x))):
        assert np.allclose(back, x, atol=1e-9) or np.allclose(back, -x, atol=1e-9)
    M = dq.to_se3(x)
    np.testing.assert_allclose(M.homogeneous, dq.to_matrix(x), atol=1e-12)


@given(axis, angle, vec3)
def test_rotation_and_translation_are_recovered(a, phi, p):
    r = dq.quat_axis_angle(a, phi)
    x = dq.from_rt(r, p)
    np.testing.assert_allclose(dq.rotation(x), r)
    np.testing.assert_allclose(dq.translation(x), p, atol=1e-9)
    R = pin.AngleAxis(phi, a / np.linalg.norm(a)).matrix()
    np.testing.assert_allclose(dq.quat_to_matrix(r), R, atol=1e-12)


@given(st.floats(-3, 3), st.floats(-1.5, 1.5), st.floats(-3, 3))
def test_rpy_matches_pinocchio(r, p, y):
    np.testing.assert_allclose(dq.quat_to_matrix(dq.quat_from_rpy(r, p, y)), pin.rpy.rpyToMatrix(r, p, y), atol=1e-12)


@given(poses())
def test_log_exp_round_trip(x):
    y = dq.log(x)
    assert y[0] == 0.0 and y[4] == 0.0  # both parts pure
    back = dq.exp(y)
    assert np.allclose(back, x, atol=1e-9) or np.allclose(back, -x, atol=1e-9)


@given(vec3, st.floats(-1e-9, 1e-9), axis)
def test_log_exp_near_identity_has_no_nan(p, tiny, a):
    for r in (np.array([1.0, 0, 0, 0]), dq.quat_axis_angle(a, tiny)):
        x = dq.from_rt(r, p)
        y = dq.log(x)
        assert np.all(np.isfinite(y))
        np.testing.assert_allclose(y[4:], np.concatenate([[0], 0.5 * p]), atol=1e-9)
        np.testing.assert_allclose(dq.exp(y), x, atol=1e-12)
    assert np.all(np.isfinite(dq.exp(np.zeros(8))))
    np.testing.assert_allclose(dq.exp(np.zeros(8)), dq.IDENTITY)


@given(axis, st.floats(0, 3.1), vec3, st.floats(-2, 2))
def test_pow_scales_angle_and_translation(a, phi, p, t):
    x = dq.from_rt(dq.quat_axis_angle(a, phi), p)
    xt = dq.pow(x, t)
    np.testing.assert_allclose(dq.rotation(xt), dq.quat_axis_angle(a, t * phi), atol=1e-9)
    np.testing.assert_allclose(dq.translation(xt), t * p, atol=1e-9)
    h = dq.pow(x, 0.5)  # decoupled: rotations compose, translations add in the parent frame
    np.testing.assert_allclose(dq.qmul(h[:4], h[:4]), x[:4], atol=1e-9)
    np.testing.assert_allclose(2 * dq.translation(h), dq.translation(x), atol=1e-9)
    np.testing.assert_allclose(dq.sqrt_rotation(x[:4]), h[:4], atol=1e-9)


@settings(max_examples=200)
@given(vec8.filter(lambda v: np.linalg.norm(v[:4]) > 1e-2))
def test_normalize_gives_unit_and_fixes_units(v):
    u = dq.normalize(v)
    assert dq.is_unit(u, tol=1e-9)
    np.testing.assert_allclose(dq.normalize(u), u, atol=1e-12)


def test_normalize_rejects_zero_primary():
    import pytest

    with pytest.raises(ValueError):
        dq.normalize(np.zeros(8))
