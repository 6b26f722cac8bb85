"""Zone routes from and to a pose inside a chained corridor: the route graph is not copied or
changed, no route crosses a corridor area, and the mouth that makes the vehicle turn round costs
the turn price (on a drafted plant: two rooms joined by a 10 m corridor)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from corridor.core.draft.output import draft_to_file
from corridor.core.grid_map import GridMap, save_ros_map
from corridor.core.planners import plan_route, route_request
from corridor.core.plant import EndHeading, load_plant

SMALL = [[-0.1, -0.2], [0.5, -0.2], [0.5, 0.2], [-0.1, 0.2]]


def _plant(tmp_path: Path):
    res = 0.05
    occ = np.ones((int(8 / res), int(24 / res)), dtype=np.uint8)
    occ[int(1 / res) : int(7 / res), int(1 / res) : int(7 / res)] = 0
    occ[int(1 / res) : int(7 / res), int(17 / res) : int(23 / res)] = 0
    occ[int(3.3 / res) : int(4.7 / res), int(7 / res) : int(17 / res)] = 0
    save_ros_map(GridMap(occ, res), tmp_path / "rooms.yaml")
    _, report = draft_to_file(str(tmp_path / "rooms.yaml"), SMALL, 0.6, str(tmp_path / "rooms.json"))
    assert report.ok
    return load_plant(tmp_path / "rooms.json")


def _mouths(plant, corridor: str) -> tuple[str, str]:
    """The corridor's neighbours (the drafted junctions at its ends), west then east."""
    west, east = sorted(plant.topology.neighbors(corridor), key=lambda z: plant.zones[z].centroid[0])
    return west, east


def test_a_start_in_a_corridor_leaves_ahead_when_turning_round_costs_more(tmp_path: Path) -> None:
    plant = _plant(tmp_path)
    corridor = plant.area_of(10.0, 4.0)
    room_a, room_b = plant.area_of(3.0, 4.0), plant.area_of(20.0, 4.0)
    mouth_a, mouth_b = _mouths(plant, corridor)  # the drafted junctions
    assert corridor not in plant.route_graph and len({room_a, room_b, mouth_a, mouth_b}) == 4
    size = (plant.route_graph.number_of_nodes(), plant.route_graph.number_of_edges())
    facing_a = EndHeading(10.0, 4.0, math.pi, 0.0)
    direct = plant.route(corridor, room_b, (), (facing_a, None))
    assert direct == [corridor, mouth_b, room_b]  # the shorter way, no price on turning round
    facing_a = EndHeading(10.0, 4.0, math.pi, 1000.0)
    around = plant.route(corridor, room_b, (), (facing_a, None))
    assert around == [corridor, mouth_a, (corridor, mouth_a, mouth_b), mouth_b, room_b]  # back on a lane
    facing_b = EndHeading(10.0, 4.0, 0.0, 1000.0)
    assert plant.route(corridor, room_b, (), (facing_b, None)) == direct
    assert (plant.route_graph.number_of_nodes(), plant.route_graph.number_of_edges()) == size


def test_a_goal_in_a_corridor_is_entered_behind_its_heading(tmp_path: Path) -> None:
    plant = _plant(tmp_path)
    corridor = plant.area_of(10.0, 4.0)
    room_a = plant.area_of(3.0, 4.0)
    mouth_a, mouth_b = _mouths(plant, corridor)
    facing_a = EndHeading(10.0, 4.0, math.pi, 1000.0)  # driving forward, it arrives from room B's side
    route = plant.route(room_a, corridor, (), (None, facing_a))
    assert route == [room_a, mouth_a, (corridor, mouth_a, mouth_b), mouth_b, corridor]
    facing_b = EndHeading(10.0, 4.0, 0.0, 1000.0)
    assert plant.route(room_a, corridor, (), (None, facing_b)) == [room_a, mouth_a, corridor]
    for ends in ((None, facing_a), (None, facing_b)):
        routes = plant.routes(room_a, corridor, 3, (), ends)
        assert routes[0] == plant.route(room_a, corridor, (), ends)
        assert all(r[-1] == corridor and corridor not in r[:-1] for r in routes)


def test_plans_from_inside_the_corridor_are_valid_either_heading(tmp_path: Path) -> None:
    plant = _plant(tmp_path)
    for theta in (0.0, math.pi):
        res = plan_route(plant, route_request((10.0, 4.0, theta), (20.0, 4.0, 0.0), "roadmap"))
        assert res.ok, res.error
