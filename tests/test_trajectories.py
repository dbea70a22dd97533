"""QuinticCircle and CallableTrajectory: values, derivatives, and refused inputs."""

import numpy as np
import pytest

from redres.errors import InputError, NonFiniteError, ShapeError
from redres.trajectories import AXES_TOLERANCE, CallableTrajectory, QuinticCircle


def test_circle_derivatives_match_finite_differences():
    u = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    w = np.array([0.0, 0.0, 1.0])
    c = QuinticCircle([0.1, 0.2, 0.3], 0.25, duration=2.0, turns=-1.5, axes=(u, w))
    h = 1e-6
    for t in (0.3, 1.0, 1.7):
        x, dx, ddx = c(t)
        np.testing.assert_allclose(np.linalg.norm(x - c.center), 0.25, rtol=1e-12)
        np.testing.assert_allclose(dx, (c(t + h)[0] - c(t - h)[0]) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(ddx, (c(t + h)[1] - c(t - h)[1]) / (2 * h), atol=1e-6)
    # through(): the point at start_angle is the given start
    start = np.array([0.5, -0.1, 0.7])
    c2 = QuinticCircle.through(start, 0.1, duration=1.0, axes=(u, w), start_angle=0.3)
    np.testing.assert_allclose(c2(0.0)[0], start, atol=1e-15)


@pytest.mark.parametrize("kwargs, text", [
    ({"turns": float("nan")}, "turns"), ({"turns": float("inf")}, "turns"), ({"turns": 0}, "turns"),
    ({"turns": "1"}, "turns"), ({"start_angle": None}, "start_angle"), ({"duration": "10"}, "duration"),
    ({"duration": 0.0}, "duration"), ({"duration": True}, "duration"),
    ({"axes": ((1.0, 0.0, 0.0), (np.nan, 1.0, 0.0))}, "axis w"),
    ({"axes": ((1.0, 0.0, 0.0), (1.0, 1.0, 0.0))}, "orthonormal"),
    ({"axes": ((2.0, 0.0, 0.0), (0.0, 1.0, 0.0))}, "orthonormal"),
    ({"axes": ((1.0, 0.0, 0.0), (0.0, 1.0, 1e-3))}, "orthonormal"),
    ({"axes": ((1.0, 0.0, 0.0),)}, "two vectors"), ({"axes": "xy"}, "two vectors"),
    ({"axes": ((1.0, 0.0), (0.0, 1.0))}, "shape"),
])
def test_circle_refuses_bad_arguments(kwargs, text):
    with pytest.raises(InputError, match=text):
        QuinticCircle([0.0, 0.0, 0.0], 0.1, **kwargs)


@pytest.mark.parametrize("radius", [0.0, -0.1, float("nan"), "0.1", None])
def test_circle_refuses_bad_radius(radius):
    with pytest.raises(InputError, match="radius"):
        QuinticCircle([0.0, 0.0, 0.0], radius)
    with pytest.raises(InputError, match="radius"):
        QuinticCircle.through([0.0, 0.0, 0.0], radius)


def test_nearly_orthonormal_axes_within_tolerance_are_accepted():
    eps = 0.1 * AXES_TOLERANCE
    QuinticCircle([0.0, 0.0, 0.0], 0.1, axes=((1.0, 0.0, 0.0), (eps, 1.0, 0.0)))


def test_callable_trajectory_checks():
    traj = CallableTrajectory(lambda t: (np.ones(2) * t, np.ones(2), np.zeros(2)), 2, 1.0)
    np.testing.assert_array_equal(traj(0.5)[0], [0.5, 0.5])
    with pytest.raises(InputError, match="dim"):
        CallableTrajectory(lambda t: t, "2", 1.0)
    with pytest.raises(InputError, match="duration"):
        CallableTrajectory(lambda t: t, 2, None)
    with pytest.raises(InputError, match="callable"):
        CallableTrajectory([1, 2], 2, 1.0)
    with pytest.raises(ShapeError, match=r"x_d at t=0.1 must have shape \(2,\)"):
        CallableTrajectory(lambda t: (np.ones(3), np.ones(2), np.zeros(2)), 2, 1.0)(0.1)
    with pytest.raises(NonFiniteError, match="dx_d"):
        CallableTrajectory(lambda t: (np.ones(2), [np.nan, 0.0], np.zeros(2)), 2, 1.0)(0.1)
