"""compose.yaml, checked structurally (no Docker engine here): one Zenoh router and three
planners that connect to it as peers, each with its own instance id, multicast scouting off, and
a Prometheus that scrapes the three."""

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
        assert service["depends_on"] == ["zenoh-router", "postgres"] and service["build"] == "."
        assert env["CORRIDOR_RESERVATIONS"].startswith("postgresql://")
        ids.add(env["CORRIDOR_INSTANCE_ID"])
    assert len(ids) == 3


def test_compose_postgres_is_the_planners_reservations_store():
    """One PostgreSQL 15 (the store's exclusion constraint, docs/fleet.md), its data in a named
    volume, its port on the host's loopback only."""
    compose = yaml.safe_load((ROOT / "compose.yaml").read_text())
    postgres = compose["services"]["postgres"]
    assert postgres["image"] == "postgres:15"
    assert postgres["ports"] == ["127.0.0.1:5432:5432/tcp"]
    volume = postgres["volumes"][0].split(":")[0]
    assert volume in compose["volumes"]
    env = postgres["environment"]
    url = compose["services"]["planner-a"]["environment"]["CORRIDOR_RESERVATIONS"]
    assert url == f"postgresql://{env['POSTGRES_USER']}:{env['POSTGRES_PASSWORD']}@postgres:5432/{env['POSTGRES_DB']}"


def test_compose_prometheus_scrapes_the_three_planners():
    """The prometheus service's configuration (deploy/prometheus.yml) names each planner at the
    metrics port its environment sets, bound inside the compose network only."""
    compose = yaml.safe_load((ROOT / "compose.yaml").read_text())
    services = compose["services"]
    prometheus = services["prometheus"]
    assert prometheus["image"].startswith("prom/prometheus:")
    assert prometheus["ports"] == ["127.0.0.1:9090:9090/tcp"]  # the UI on the host's loopback only
    source, target = prometheus["volumes"][0].split(":")[:2]
    assert f"--config.file={target}" in prometheus["command"]
    config = yaml.safe_load((ROOT / source).read_text())
    targets = [t for job in config["scrape_configs"] for c in job["static_configs"] for t in c["targets"]]
    planners = {name: s for name, s in services.items() if name.startswith("planner-")}
    expected = []
    for name, service in planners.items():
        env = service["environment"]
        assert env["CORRIDOR_METRICS_HOST"] == "0.0.0.0" and "ports" not in service  # not published
        expected.append(f"{name}:{env['CORRIDOR_METRICS_PORT']}")
    assert sorted(targets) == sorted(expected) and len(targets) == 3
    dockerfile = (ROOT / "Dockerfile").read_text()
    exposed = [line.split()[1:] for line in dockerfile.splitlines() if line.startswith("EXPOSE")]
    metrics_port = planners["planner-a"]["environment"]["CORRIDOR_METRICS_PORT"]
    assert len(exposed) == 1 and f"{metrics_port}/tcp" in exposed[0], exposed
