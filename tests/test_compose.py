"""compose.yaml, checked structurally (no Docker engine here): one Zenoh router and three
planners that connect to it as peers, each with its own instance id, multicast scouting off."""

from __future__ import annotations

from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def test_compose_runs_a_router_and_three_planners():
    compose = yaml.safe_load((ROOT / "compose.yaml").read_text())
    services = compose["services"]
    router = services["zenoh-router"]
    assert router["image"].startswith("eclipse/zenoh:")
    config = router["volumes"][0].split(":")[0]
    assert (ROOT / config).is_file(), config
    planners = {name: s for name, s in services.items() if name.startswith("planner-")}
    assert sorted(planners) == ["planner-a", "planner-b", "planner-c"]
    ids = set()
    for name, service in planners.items():
        env = service["environment"]
        assert env["CORRIDOR_MODE"] == "peer" and env["CORRIDOR_CONNECT"] == "tcp/zenoh-router:7447"
        assert env["CORRIDOR_MULTICAST_SCOUTING"] == "false"
        assert env["CORRIDOR_INSTANCE_ID"] == name
        assert service["depends_on"] == ["zenoh-router"] and service["build"] == "."
        ids.add(env["CORRIDOR_INSTANCE_ID"])
    assert len(ids) == 3
