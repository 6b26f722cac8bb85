"""``corridor bench traffic --service``: its mission policies through a real ``corridor serve``
(subprocess, Zenoh TCP on loopback), the blocker a ``blocked`` reply names, and a bad ``--policy``
refused naming the flag."""

from __future__ import annotations

import json

import pytest

from corridor.service.cli import main
from corridor.tools.bench_traffic_service import blocker_of


def test_the_blocker_is_the_vehicle_a_blocked_reply_names():
    reply = {"status": "error", "error": {"code": "blocked", "message": "vehicle 'agv3' is blocked by vehicle "
                                          "'agv15' on A1/14,24: vehicle 'agv15' stands on A1/14,24"}}
    assert blocker_of(reply) == "agv15"
    assert blocker_of({"status": "error", "error": {"code": "no_path", "message": "blocked by vehicle 'x'"}}) is None
    assert blocker_of({"status": "ok"}) is None


@pytest.mark.service
def test_both_policies_run_through_a_real_service(capsys):
    assert main(["bench", "traffic", "--service", "--vehicles", "3", "--missions", "4", "--json"]) == 0
    results = json.loads(capsys.readouterr().out)
    assert [r["policy"] for r in results] == ["random", "dispatch"]
    for res in results:
        reserved, plain = res["rows"]
        assert reserved["count"] == plain["count"] == 4
        assert sum(reserved["codes"].values()) == 4 and res["missions"] == reserved["codes"].get("ok", 0)


def test_a_bad_policy_is_refused_naming_it(capsys):
    assert main(["bench", "traffic", "--service", "--policy", "random,nearest"]) != 0
    err = capsys.readouterr().err
    assert "policy='random,nearest'" in err and "dispatch" in err and "Traceback" not in err
