import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from geometry.transforms import (
    compose,
    euler_zyx_from_rotation,
    relative_transform,
    rot_x,
    rot_y,
    rot_z,
    rotation_angle,
    rotation_from_euler_zyx,
    se3,
    se3_inverse,
    so3_exp,
    so3_log,
    transform_points,
)

angles = st.floats(-3.0, 3.0)
vectors = st.lists(st.floats(-100, 100), min_size=3, max_size=3)


def test_elementary_rotations_by_hand():
    quarter = np.pi / 2
    np.testing.assert_allclose(rot_z(quarter) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rot_x(quarter) @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(rot_y(quarter) @ [0, 0, 1], [1, 0, 0], atol=1e-12)


def test_axis_angle_golden():
    R = so3_exp([0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(R, rot_z(np.pi / 2), atol=1e-12)
    np.testing.assert_allclose(so3_log(rot_x(0.3)), [0.3, 0.0, 0.0], atol=1e-12)
    assert abs(rotation_angle(rot_y(-1.2)) - 1.2) < 1e-12


@given(st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3))
def test_axis_angle_round_trip(v):
    v = np.array(v)
    R = so3_exp(v)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(so3_exp(so3_log(R)), R, atol=1e-10)


@given(angles, st.floats(-1.5, 1.5), angles)
def test_euler_round_trip(yaw, pitch, roll):
    R = rotation_from_euler_zyx(yaw, pitch, roll)
    np.testing.assert_allclose(rotation_from_euler_zyx(*euler_zyx_from_rotation(R)), R, atol=1e-10)
    _y, p, _r = euler_zyx_from_rotation(R)
    assert abs(p - pitch) < 1e-9


@settings(max_examples=50)
@given(angles, angles, vectors, vectors)
def test_se3_inverse_and_composition(a, b, t1, t2):
    T_a_from_b = se3(rot_z(a) @ rot_x(b), t1)
    T_b_from_c = se3(rot_y(b), t2)
    np.testing.assert_allclose(T_a_from_b @ se3_inverse(T_a_from_b), np.eye(4), atol=1e-9)
    T_a_from_c = compose(T_a_from_b, T_b_from_c)
    p_c = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(
        transform_points(T_a_from_c, p_c),
        transform_points(T_a_from_b, transform_points(T_b_from_c, p_c)),
        atol=1e-9,
    )
    np.testing.assert_allclose(relative_transform(T_a_from_b, T_a_from_c), T_b_from_c, atol=1e-9)


def test_transform_points_golden():
    T = se3(rot_z(np.pi / 2), [10.0, 0.0, 0.0])
    np.testing.assert_allclose(
        transform_points(T, [[1.0, 0.0, 0.0]]), [[10.0, 1.0, 0.0]], atol=1e-12
    )
