"""The exact geometry of every part, sampled by the pure-Python sampler, gives back the planner's
poses; at another spacing it stays on the same curves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.station_pairs import station_pair_replies

from corridor.schemas.path_sampling import sample_bezier, sample_motions, sample_parts
from corridor.schemas.wire import Motion


def _rows(reply) -> np.ndarray:
    p = reply.path
    return np.column_stack([p.x, p.y, p.theta, p.gear])


def _heading_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.angle(np.exp(1j * (a - b))))))


def test_every_station_pair_samples_back_to_the_planned_poses_within_1_mm():
    replies = station_pair_replies()
    assert len(replies) == 14 * 13
    for pair, reply in replies.items():
        assert reply.status == "ok", (pair, reply.error)
        rows, ranges = sample_parts(reply.parts, reply.spacing)
        sampled, planned = np.array(rows), _rows(reply)
        assert sampled.shape == planned.shape, pair
        assert np.max(np.hypot(*(sampled[:, :2] - planned[:, :2]).T)) < 1e-3, pair
        assert _heading_error(sampled[:, 2], planned[:, 2]) < 1e-6, pair
        assert np.array_equal(sampled[:, 3], planned[:, 3]), pair
        assert ranges == [(p.start, p.end) for p in reply.parts], pair


def test_geometry_is_what_each_part_is():
    radius = 1.6
    for pair, reply in station_pair_replies().items():
        for part in reply.parts:
            g = part.geometry
            assert g is not None, (pair, part.label)
            if part.kind == "hybrid_astar":
                assert not g.beziers and all(m.length > 0 and m.gear in (1, -1) for m in g.motions)
                assert all(m.curvature == 0.0 or math.isclose(abs(m.curvature), 1 / radius) for m in g.motions)
                assert g.analytic_from is None or 0 <= g.analytic_from < len(g.motions)
                assert math.isclose(sum(m.length for m in g.motions), part.length, rel_tol=1e-6, abs_tol=1e-6)
            else:
                assert g.beziers and not g.motions
                for a, b in zip(g.beziers, g.beziers[1:], strict=False):
                    assert a.to_node == b.from_node, (pair, part.label)
                if part.kind == "entry":
                    assert g.beziers[-1].gear == -1  # the default plant docks in reverse


@pytest.mark.parametrize("spacing", [0.02, 0.3, 1.0])
def test_other_spacings_keep_to_the_curves(spacing):
    reply = station_pair_replies()[("13", "19")]
    rows = np.array(sample_parts(reply.parts, spacing)[0])
    planned = _rows(reply)
    steps = np.hypot(*np.diff(rows[:, :2], axis=0).T)
    assert steps.max() <= spacing + 1e-9
    assert np.allclose(rows[0, :3], planned[0, :3]) and np.allclose(rows[-1, :2], planned[-1, :2])
    # every sample lies on the planned path (dense at 5 cm): within half a step's sagitta plus 1 mm
    gaps = [np.min(np.hypot(planned[:, 0] - x, planned[:, 1] - y)) for x, y in rows[:, :2]]
    assert max(gaps) < 0.026 + 1e-3
    assert math.isclose(steps.sum(), reply.metrics.length, rel_tol=0.01)


def test_motions_sample_exact_lines_and_arcs():
    quarter = math.pi / 2
    rows = sample_motions((0.0, 0.0, 0.0), [Motion(1.0, quarter, 1), Motion(0.0, 1.0, -1)], 0.1)
    x, y, th, gear = rows[16]
    assert math.isclose(x, 1.0, abs_tol=1e-12) and math.isclose(y, 1.0, abs_tol=1e-12)
    assert math.isclose(th, quarter) and gear == -1  # the cusp pose leaves in reverse
    assert math.isclose(rows[-1][1], 0.0, abs_tol=1e-12) and rows[-1][3] == -1
    line = sample_bezier([(0.0, 0.0), (1.0, 0.0)], -1, 0.25)
    assert [r[0] for r in line] == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert all(math.isclose(abs(r[2]), math.pi) for r in line)


def test_bad_spacing_is_refused():
    reply = station_pair_replies()[("13", "19")]
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="spacing"):
            sample_parts(reply.parts, bad)
