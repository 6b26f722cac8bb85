"""The zone-route Dijkstra on arrays (``corridor.core.plant.route_search``) returns exactly the
route networkx's ``dijkstra_path`` returns with the routing's edge-weight functions (the same
ties), on the shipped plants and a drafted TUW plant: random pairs of areas, chained corridors
as start or goal with headings (turn-round prices), banned chains."""

from __future__ import annotations

import math
import os
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from corridor.core.draft.output import draft_to_file
from corridor.core.plant import EndHeading, load_plant, route_search
from corridor.core.plant.routing import _graph_for, zone_route

ROOT = Path(__file__).resolve().parents[1]
SHARED_MAPS = Path(os.environ.get("CORRIDOR_SHARED_MAPS") or ROOT.parent / "shared" / "maps")
TUW032 = SHARED_MAPS / "tuw_multi_robot_warehouse" / "warehouse032" / "map.yaml"
SMALL = [[-0.1, -0.2], [0.5, -0.2], [0.5, 0.2], [-0.1, 0.2]]


def _networkx_route(plant, a, b, banned, ends):
    graph, weight = _graph_for(plant.route_graph, plant.topology, plant.openings, plant.chains, plant.zones, a, b,
                               banned, *ends)
    try:
        return nx.dijkstra_path(graph, a, b, weight=weight)
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return None


def _heading(plant, area, rng) -> EndHeading:
    x, y = plant.zones[area].centroid.tolist()
    return EndHeading(x, y, float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(0.0, 20.0)))


def _compare(plant, pairs: int, seed: int) -> int:
    """Routes compared (every one equal), of ``pairs`` random pairs of areas."""
    rng = np.random.default_rng(seed)
    areas = sorted(a for a in plant.zones if a in plant.topology)
    chains = sorted(plant.chains)
    compared = 0
    for _ in range(pairs):
        a, b = (areas[int(i)] for i in rng.integers(0, len(areas), 2))
        ends = (_heading(plant, a, rng) if rng.random() < 0.7 else None,
                _heading(plant, b, rng) if rng.random() < 0.7 else None)
        banned = [chains[int(i)] for i in rng.integers(0, len(chains), 3)] if chains and rng.random() < 0.3 else []
        ours = zone_route(plant.route_graph, plant.topology, plant.openings, plant.chains, plant.zones, a, b,
                          banned, *ends)
        assert ours == _networkx_route(plant, a, b, banned, ends) or a == b, (a, b, banned, ends)
        compared += ours is not None
    return compared


@pytest.mark.parametrize("queue_nodes", [0, 10**9], ids=["numba-kernel", "python-queue"])
@pytest.mark.parametrize("name", ["default_plant.yaml", "warehouse_plant.yaml"])
def test_array_routes_equal_networkx_routes_on_the_shipped_plants(name: str, queue_nodes: int,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(route_search, "PURE_PYTHON_NODES", queue_nodes)
    plant = load_plant(ROOT / "maps" / name)
    assert _compare(plant, 400, 23) > 100


@pytest.mark.skipif(not TUW032.exists(), reason="shared maps folder absent")
def test_array_routes_equal_networkx_routes_on_a_drafted_tuw_plant(tmp_path: Path) -> None:
    out = tmp_path / "p.json"
    draft_to_file(str(TUW032), SMALL, 0.6, str(out))
    plant = load_plant(out)
    plant.prepare_routing()
    virtual = [a for a in plant.zones if a in plant.topology and a not in plant.route_graph]
    assert virtual  # chained corridors: the companion graph's weights are exercised
    assert _compare(plant, 600, 5) > 300
