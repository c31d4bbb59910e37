"""The terrain estimate of the recorded reference (``reference/terrain.py``, the Python twin of
``controller/c/terrain.c``; the C laws meet it bit for bit, tests/controller/c/): plain
functions, exact numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference import terrain as ter


def test_plane_through_four_contact_points_is_exact():
    a, b, c = 0.02, math.tan(0.17), -0.05
    pts = [(x, y, a + b * x + c * y) for x, y in ((0.3, 0.15), (0.25, -0.16), (-0.2, 0.14),
                                                  (-0.27, -0.15))]
    plane = ter.fit_plane(pts)
    assert plane == pytest.approx((a, b, c), abs=1e-12)
    assert ter.height(plane, 1.0, 2.0) == pytest.approx(a + b + 2 * c)
    n = ter.normal(plane)
    assert np.linalg.norm(n) == pytest.approx(1.0)
    assert np.dot(n, (1.0, 0.0, b)) == pytest.approx(0.0, abs=1e-12)  # normal to the slope


def test_points_on_a_line_give_a_level_plane_at_their_mean():
    plane = ter.fit_plane([(0.0, 0.0, 0.01), (1.0, 0.0, 0.03), (2.0, 0.0, 0.02)])
    assert plane == (pytest.approx(0.02), 0.0, 0.0)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
def test_attitude_of_a_body_parallel_to_the_plane(yaw):
    rise = math.tan(0.1)  # ground rising along the heading
    plane = (0.0, rise * math.cos(yaw), rise * math.sin(yaw))
    roll, pitch = ter.attitude(plane, math.cos(yaw), math.sin(yaw))
    assert pitch == pytest.approx(-0.1) and roll == pytest.approx(0.0, abs=1e-12)
    left = (0.0, -rise * math.sin(yaw), rise * math.cos(yaw))  # rising to the left
    roll, pitch = ter.attitude(left, math.cos(yaw), math.sin(yaw))
    assert roll == pytest.approx(0.1) and pitch == pytest.approx(0.0, abs=1e-12)


def test_forces_are_limited_to_the_friction_cone():
    n = (0.0, 0.0, 1.0)
    assert ter.inside_cone((10.0, 0.0, 100.0), n, 0.5) == (10.0, 0.0, 100.0)  # inside: as is
    f = ter.inside_cone((80.0, 60.0, 100.0), n, 0.5)
    assert f == pytest.approx((40.0, 30.0, 100.0))  # tangential 100 N -> 50 N, same direction
    f = ter.inside_cone((80.0, 60.0, 100.0), n, 0.5, carried=20.0)
    assert math.hypot(f[0], f[1]) == pytest.approx(60.0)  # 0.5 x (100 + 20) N
    assert ter.inside_cone((5.0, 0.0, -3.0), n, 0.5) == (5.0, 0.0, -3.0)  # pulling: left alone
    s = math.sin(0.2)
    tilted = (-s, 0.0, math.cos(0.2))
    f = ter.inside_cone((0.0, 0.0, 100.0), tilted, 0.1)  # vertical force on a 0.2 rad slope
    fn = np.dot(f, tilted)
    assert fn == pytest.approx(100.0 * math.cos(0.2))
    assert np.linalg.norm(np.array(f) - fn * np.array(tilted)) == pytest.approx(0.1 * fn)
