"""Zone geometry: the even-odd rule, self-intersection, openings between zones."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from corridor.core.zones import (
    Zone,
    derive_opening,
    points_in_rings,
    rect_ring,
    self_intersections,
)

U_SHAPE = np.array([[0, 0], [6, 0], [6, 5], [4, 5], [4, 2], [2, 2], [2, 5], [0, 5]], dtype=float)


def test_even_odd_concave_zone() -> None:
    z = Zone("U", "machine_area", (U_SHAPE,))
    assert z.contains(1, 4) and z.contains(5, 4) and z.contains(3, 1)
    assert not z.contains(3, 4)  # the notch
    assert not z.contains(7, 1) and not z.contains(-0.1, 2)


def test_even_odd_holes_and_nested_rings() -> None:
    outer = rect_ring(0, 0, 10, 10)
    hole = rect_ring(3, 3, 7, 7)
    island = rect_ring(4.5, 4.5, 5.5, 5.5)  # a ring inside the hole: inside again (even-odd)
    z = Zone("H", "machine_area", (outer, hole, island))
    assert z.contains(1, 1)
    assert not z.contains(4, 4)  # in the hole
    assert z.contains(5, 5)  # on the island
    assert not z.contains(11, 5)
    # orientation of the rings does not matter for the even-odd rule
    z2 = Zone("H2", "machine_area", (outer, hole[::-1]))
    assert not z2.contains(4, 4) and z2.contains(1, 1)


@settings(max_examples=80, deadline=None)
@given(st.floats(-5, 15), st.floats(-5, 15))
def test_even_odd_matches_rectangle_test(x, y) -> None:
    inside = points_in_rings(np.array([[x, y]]), [rect_ring(0, 0, 10, 4)])[0]
    if min(abs(x), abs(x - 10), abs(y), abs(y - 4)) > 1e-9:
        assert inside == (0 < x < 10 and 0 < y < 4)


def test_self_intersection() -> None:
    bow_tie = np.array([[0, 0], [4, 4], [4, 0], [0, 4]], dtype=float)
    assert self_intersections(bow_tie)
    assert self_intersections(U_SHAPE) == []
    assert self_intersections(rect_ring(0, 0, 1, 1)) == []
    folded = np.array([[0, 0], [4, 0], [2, 0], [2, 3]], dtype=float)  # edge folds back on itself
    assert self_intersections(folded)


def test_opening_of_touching_zones_points_into_the_next_zone() -> None:
    room = Zone("A", "machine_area", (rect_ring(0, 0, 10, 10),))
    corridor = Zone("C", "corridor", (rect_ring(10, 4, 16, 6),))
    op = derive_opening(room, corridor)
    assert op is not None and op.source == "touch"
    assert sorted([op.p0[1], op.p1[1]]) == pytest.approx([4, 6])
    assert op.midpoint == pytest.approx([10, 5])
    assert op.heading_into("C") == pytest.approx(0.0)
    assert abs(op.heading_into("A")) == pytest.approx(math.pi)


def test_opening_of_overlapping_zones_runs_across_the_overlap() -> None:
    room = Zone("A", "machine_area", (rect_ring(0, 0, 10, 10),))
    corridor = Zone("C", "corridor", (rect_ring(9.5, 4, 16, 6),))
    op = derive_opening(room, corridor)
    assert op is not None and op.source == "overlap"
    assert op.midpoint == pytest.approx([9.75, 5])
    assert op.width == pytest.approx(2.0)
    assert op.heading_into("C") == pytest.approx(0.0, abs=1e-9)


def test_opening_clipped_to_the_longest_free_run() -> None:
    room = Zone("A", "machine_area", (rect_ring(0, 0, 10, 10),))
    wide = Zone("C", "corridor", (rect_ring(10, 0, 16, 10),))

    def is_free(points: np.ndarray) -> np.ndarray:  # walls except y in (2, 3) and (5, 8)
        y = points[:, 1]
        return ((y > 2) & (y < 3)) | ((y > 5) & (y < 8))

    op = derive_opening(room, wide, is_free=is_free, spacing=0.01)
    assert op.midpoint == pytest.approx([10, 6.5], abs=0.02)
    assert op.width == pytest.approx(3.0, abs=0.03)


def test_no_opening_when_apart_or_blocked() -> None:
    a = Zone("A", "machine_area", (rect_ring(0, 0, 1, 1),))
    b = Zone("B", "machine_area", (rect_ring(3, 0, 4, 1),))
    assert derive_opening(a, b) is None
    c = Zone("C", "corridor", (rect_ring(1, 0, 2, 1),))
    assert derive_opening(a, c, is_free=lambda p: np.zeros(len(p), dtype=bool)) is None
    op = derive_opening(a, b, explicit=((2, 0), (2, 1)))
    assert op is not None and op.source == "explicit" and op.heading_into("B") == pytest.approx(0.0)
