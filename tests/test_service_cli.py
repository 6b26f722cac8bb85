"""``corridor serve`` as a real process: one ready line with the key expressions, ``corridor
health`` exit codes, ``corridor request``, settings from the environment, SIGTERM drain."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import pytest
from support.logged_process import start_logged
from support.service import free_port

from corridor.schemas.wire import PlanReply

CORRIDOR = Path(sys.executable).with_name("corridor")


def _corridor(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([str(CORRIDOR), *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """``corridor serve`` on a free port, endpoints, queue size and reservation store from
    CORRIDOR_* variables."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    store = tmp_path_factory.mktemp("reservations") / "r.sqlite"
    env = dict(os.environ, CORRIDOR_LISTEN=endpoint, CORRIDOR_QUEUE_SIZE="17", CORRIDOR_INSTANCE_ID="cli-test",
               CORRIDOR_RESERVATIONS=f"sqlite:///{store}")
    began = time.perf_counter()
    logged = start_logged([str(CORRIDOR), "serve", "--no-multicast"], env)
    try:
        assert logged.ready.wait(120), logged.output()[-3000:]
        startup = time.perf_counter() - began
        yield {"endpoint": endpoint, "proc": logged.proc, "lines": logged.lines, "startup": startup, "store": store}
    finally:
        logged.stop(grace=None)


@pytest.mark.service
def test_ready_line_names_every_key_expression(served):
    ready = [line for line in served["lines"] if " ready in " in line]
    assert len(ready) == 1
    line = ready[0]
    for key in ("plan", "stations", "plant", "health", "telemetry"):
        assert f"corridor/default/{key} " in line
    assert "corridor/default/telemetry/requests" in line
    assert "corridor/default/service/cli-test" in line
    assert "queue 17" in line
    print(f"corridor serve: spawn to ready line {served['startup']:.2f} s; {line.strip()}")


@pytest.mark.service
def test_request_reserve_prints_a_reserved_timed_plan(served):
    endpoint = served["endpoint"]
    route = ("--from", "11", "--to", "15", "--connect", endpoint, "--no-multicast", "--timeout", "30")
    reply = _corridor("request", *route, "--vehicle", "cli-a", "--reserve", "--depart-at", "now+30", "--json",
                      "--poses", "sampled", timeout=120)
    assert reply.returncode == 0, reply.stderr
    plan = msgspec.json.decode(reply.stdout, type=PlanReply)
    assert plan.reserved and plan.plan_id and len(plan.path.t) == len(plan.path.x) > 100
    assert plan.path.t[0] >= time.time() and served["store"].exists()  # the store CORRIDOR_RESERVATIONS names
    again = _corridor("request", *route, "--vehicle", "cli-b", "--reserve", "--depart-at", "now+30", timeout=120)
    assert again.returncode == 1 and "blocked" in again.stderr and "cli-a" in again.stderr
    refused = _corridor("request", *route, "--reserve")
    assert refused.returncode == 1 and "bad_request (vehicle)" in refused.stderr


@pytest.mark.service
def test_health_and_request_commands(served):
    endpoint = served["endpoint"]
    health = _corridor("health", "--connect", endpoint, "--no-multicast")
    assert health.returncode == 0, health.stderr
    assert health.stdout.startswith("healthy: plant default") and "cli-test" in health.stdout
    reply = _corridor("request", "--from", "13", "--to", "19", "--connect", endpoint, "--no-multicast", "--json",
                      "--poses", "sampled")
    assert reply.returncode == 0, reply.stderr
    plan = msgspec.json.decode(reply.stdout, type=PlanReply)
    assert plan.status == "ok" and plan.instance == "cli-test" and len(plan.path) > 100
    text = _corridor("request", "--from", "13", "--to", "19", "--connect", endpoint, "--no-multicast")
    assert text.returncode == 0 and "from cache" in text.stdout and "entry 19" in text.stdout
    bad = _corridor("request", "--from", "13", "--to", "999", "--connect", endpoint, "--no-multicast")
    assert bad.returncode == 1 and "unknown_station" in bad.stderr
    other = _corridor("health", "--connect", endpoint, "--no-multicast", "--plant-id", "nowhere", "--timeout", "1")
    assert other.returncode == 1 and "unknown_plant" not in other.stdout and "no running instance" in other.stderr


@pytest.mark.service
def test_request_takes_the_pose_and_output_options_of_plan(served):
    """``--poses``/``--spacing`` and ``--emit vda5050``/``nav_msgs`` mean what they mean for
    ``corridor plan``: the same poses, the same order, the same Path."""
    connect = ("--connect", served["endpoint"], "--no-multicast")
    route = ("--from", "13", "--to", "19")

    def both(*options: str) -> tuple[subprocess.CompletedProcess, subprocess.CompletedProcess]:
        asked = _corridor("request", *route, *options, *connect, timeout=120)
        planned = _corridor("plan", *route, *options, timeout=120)
        assert asked.returncode == 0 and planned.returncode == 0, (asked.stderr, planned.stderr)
        return asked, planned

    for options in (("--poses", "sampled"), ("--spacing", "0.25"), ("--poses", "none"), ()):
        asked, planned = both("--json", *options)
        a, p = (msgspec.json.decode(r.stdout, type=PlanReply) for r in (asked, planned))
        assert len(a.path) == len(p.path) and a.path.spacing == p.path.spacing, options
        if options not in (("--poses", "none"), ()):  # none is the default, as on the wire
            assert len(a.path) > 100
            assert max(abs(u - v) for u, v in zip(a.path.x + a.path.y, p.path.x + p.path.y, strict=True)) < 1e-6
    for version in ("2.0.0", "2.1.0", "3.0.0"):
        asked, planned = both("--emit", "vda5050", "--vda-version", version)
        a, p = json.loads(asked.stdout), json.loads(planned.stdout)
        assert a["version"] == version and a["orderId"].startswith("13-19-") and a["orderId"] != p["orderId"]
        assert [n["nodeId"] for n in a["nodes"]] == [n["nodeId"] for n in p["nodes"]]
        assert [e["trajectory"] for e in a["edges"]] == [e["trajectory"] for e in p["edges"]]
    bad = _corridor("request", *route, "--spacing", "0", *connect)
    assert bad.returncode == 1 and "spacing" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.parametrize("command", [("request", "--from", "13", "--to", "19"), ("stations",), ("telemetry",)])
@pytest.mark.service
def test_no_reachable_service_is_one_error_line(command):
    port = free_port()
    done = _corridor(*command, "--connect", f"tcp/127.0.0.1:{port}", "--no-multicast")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.startswith("error: unreachable: cannot open a Zenoh session") and str(port) in done.stderr


@pytest.mark.service
def test_request_writes_the_nav_msgs_path_of_plan(served):
    pytest.importorskip("rosbags")
    from corridor.schemas.ros2_path import decode_nav_path

    connect = ("--connect", served["endpoint"], "--no-multicast")
    options = ("--from", "13", "--to", "19", "--output", "nav_msgs", "--frame-id", "plant")
    asked = subprocess.run([str(CORRIDOR), "request", *options, *connect], capture_output=True, timeout=120)
    planned = subprocess.run([str(CORRIDOR), "plan", *options], capture_output=True, timeout=120)
    assert asked.returncode == 0 and planned.returncode == 0, (asked.stderr, planned.stderr)
    a, p = decode_nav_path(asked.stdout), decode_nav_path(planned.stdout)
    assert a.header.frame_id == "plant" and len(a.poses) == len(p.poses) > 100
    span = [(x.poses[-1].header.stamp.sec - x.poses[0].header.stamp.sec) for x in (a, p)]
    assert abs(span[0] - span[1]) <= 1
    assert abs(a.poses[-1].pose.position.x - p.poses[-1].pose.position.x) < 1e-6


@pytest.mark.service
def test_request_plot_draws_the_reply(served, tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "request.png"
    result = _corridor(
        "request", "--from", "13", "--to", "19", "--connect", served["endpoint"], "--no-multicast", "--plot", str(out)
    )
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


@pytest.mark.service
def test_sigterm_drains_and_exits_cleanly(served):
    proc = served["proc"]
    endpoint = served["endpoint"]
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 0
    assert any("draining" in line for line in served["lines"])
    assert served["lines"][-1].rstrip().endswith("stopped")
    after = _corridor("health", "--connect", endpoint, "--no-multicast", "--timeout", "1")
    assert after.returncode == 1


@pytest.mark.service
def test_health_exits_1_when_nothing_listens():
    result = _corridor("health", "--connect", f"tcp/127.0.0.1:{free_port()}", "--no-multicast", "--timeout", "1")
    assert result.returncode == 1 and "unhealthy" in result.stderr


@pytest.mark.service
def test_bad_settings_exit_non_zero_with_one_line():
    env = dict(os.environ, CORRIDOR_QUEUE_SIZE="0")
    result = subprocess.run([str(CORRIDOR), "serve"], capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 2
    assert "queue_size" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.service
def test_bad_zenoh_config_fails_fast_with_one_line(tmp_path):
    bad = tmp_path / "zenoh.json5"
    bad.write_text("{not json5")
    began = time.perf_counter()
    result = _corridor("serve", "--zenoh-config", str(bad))
    assert result.returncode == 2
    errors = [line for line in result.stdout.splitlines() if "ERROR" in line]
    assert len(errors) == 1 and "zenoh session failed" in errors[0]
    assert str(bad) in errors[0] and ".rs:" not in errors[0]  # names the file, no Rust source path
    assert "plant default loaded" not in result.stdout  # checked before loading the plant
    assert time.perf_counter() - began < 30


def test_a_zenoh_config_files_mode_wins_over_our_default(tmp_path, monkeypatch):
    from corridor.clients.client import make_config
    from corridor.service.settings import ServiceSettings, zenoh_config

    path = tmp_path / "zenoh.json5"
    path.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:1"] } }')
    assert json.loads(zenoh_config(ServiceSettings(zenoh_config=str(path))).get_json("mode")) == "client"
    assert json.loads(zenoh_config(ServiceSettings(zenoh_config=str(path), mode="peer")).get_json("mode")) == "peer"
    assert json.loads(zenoh_config(ServiceSettings()).get_json("mode")) == "peer"
    assert json.loads(make_config(config_file=str(path)).get_json("mode")) == "client"
    monkeypatch.setenv("ZENOH_CONFIG", str(path))  # Zenoh's own variable
    assert json.loads(zenoh_config(ServiceSettings()).get_json("mode")) == "client"
    assert json.loads(make_config().get_json("mode")) == "client"
