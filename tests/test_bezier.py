"""Bezier curves: evaluation against de Casteljau, curvature, sampling, reverse convention."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from corridor.core.bezier import Bezier, curvature, evaluate
from corridor.core.errors import InputError


def de_casteljau(ctrl: np.ndarray, t: float) -> np.ndarray:
    pts = np.array(ctrl, dtype=float)
    while len(pts) > 1:
        pts = (1 - t) * pts[:-1] + t * pts[1:]
    return pts[0]


coords = st.floats(-20, 20, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(coords, coords), min_size=2, max_size=7), st.floats(0, 1))
def test_evaluation_matches_de_casteljau(points, t) -> None:
    ctrl = np.array(points)
    assert np.allclose(evaluate(ctrl, t)[0], de_casteljau(ctrl, t), atol=1e-9)


def test_derivative_matches_finite_difference() -> None:
    ctrl = np.array([[0, 0], [2, 3], [5, -1], [7, 2], [9, 0]], dtype=float)
    for t in (0.1, 0.37, 0.8):
        h = 1e-6
        fd = (de_casteljau(ctrl, t + h) - de_casteljau(ctrl, t - h)) / (2 * h)
        assert np.allclose(evaluate(ctrl, t, 1)[0], fd, atol=1e-5)


def test_quarter_circle_curvature_and_sign() -> None:
    r = 3.0
    ctrl = np.array([[r, 0], [r, 0.5523 * r], [0.5523 * r, r], [0, r]])  # counter-clockwise arc
    kappa = curvature(ctrl, np.linspace(0, 1, 101))
    assert np.all(kappa > 0)
    assert np.allclose(kappa, 1 / r, rtol=0.03)
    assert Bezier(ctrl).length == pytest.approx(math.pi / 2 * r, rel=1e-3)


def test_line_sampling_spacing_ends_and_heading() -> None:
    b = Bezier(np.array([[1.0, 1.0], [4.0, 5.0]]))
    poses = b.sample(0.07)
    steps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert steps.max() <= 0.07 + 1e-9
    assert np.allclose(poses[0, :2], [1, 1]) and np.allclose(poses[-1, :2], [4, 5])
    assert np.allclose(poses[:, 2], math.atan2(4, 3))
    assert np.all(poses[:, 3] == 1)
    assert b.length == pytest.approx(5.0)


def test_sampled_heading_change_matches_curvature() -> None:
    ctrl = np.array([[0, 0], [3, 0], [4, 2], [6, 3]], dtype=float)
    b = Bezier(ctrl)
    poses = b.sample(0.01)
    ds = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    dth = np.diff(np.unwrap(poses[:, 2]))
    discrete = np.abs(dth / ds).max()
    assert discrete == pytest.approx(b.max_curvature(), rel=0.02)


def test_reverse_segment_heading_is_tangent_plus_pi() -> None:
    ctrl = np.array([[0, 0], [2, 0], [3, 1]], dtype=float)
    fwd, rev = Bezier(ctrl, 1), Bezier(ctrl, -1)
    pf, pr = fwd.sample(0.1), rev.sample(0.1)
    assert np.allclose(pf[:, :2], pr[:, :2])
    diff = (pr[:, 2] - pf[:, 2] - math.pi + math.pi) % (2 * math.pi) - math.pi
    assert np.allclose(diff, 0, atol=1e-9)
    assert np.all(pr[:, 3] == -1)
    # the vehicle reversing along the curve moves opposite to its heading
    d = np.diff(pr[:, :2], axis=0)
    along = d[:, 0] * np.cos(pr[:-1, 2]) + d[:, 1] * np.sin(pr[:-1, 2])
    assert np.all(along < 0)


def test_repeated_control_point_keeps_a_defined_heading() -> None:
    b = Bezier(np.array([[0, 0], [0, 0], [1, 1], [2, 1]], dtype=float))
    assert b.start_pose()[2] == pytest.approx(math.atan2(1, 1), abs=1e-3)


@pytest.mark.parametrize("bad", [[[0, 0]], [[0, 0, 0], [1, 1, 1]], [[0, 0], [float("nan"), 1]]])
def test_invalid_control_points(bad) -> None:
    with pytest.raises(InputError) as info:
        Bezier(np.array(bad, dtype=float))
    assert info.value.field == "control_points"
