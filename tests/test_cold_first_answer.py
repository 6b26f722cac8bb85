"""A cold ``corridor serve`` (empty numba cache) with the shipped prepared-leg snapshot answers a
station pair before its helper has compiled the search kernel; a search asked for meanwhile
waits at the gate (or times out saying so) and is answered once the kernel is cached."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest
from support.logged_process import start_logged
from support.service import free_port

from corridor.clients.client import PlannerClient

CORRIDOR = Path(sys.executable).with_name("corridor")
GATE_OPEN = "search kernel cached by the helper"


@pytest.mark.service
def test_a_cold_serve_answers_a_station_pair_before_the_search_kernel_exists(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"), CORRIDOR_PRECOMPILE="1")
    served = start_logged([str(CORRIDOR), "serve", "-l", endpoint, "--no-multicast-scouting"], env)
    client = None
    try:
        assert served.ready.wait(600), served.output()[-3000:]
        log = served.output()
        assert "prepared legs beside every plant" in log and "120 prepared legs read" in log, log
        client = PlannerClient("default", connect=endpoint, multicast_scouting=False, timeout=60)
        pair = client.plan("13", "19", algorithm="roadmap", timeout=30)
        gate_was_closed = not served.seen(GATE_OPEN)
        assert pair.status == "ok", pair
        assert gate_was_closed, "the helper cached the search kernel before the first answer: nothing shown"
        searched, waits = None, []
        until = time.monotonic() + 900
        while time.monotonic() < until:  # a search: waits at the gate until the helper has cached the kernel
            searched = client.plan("13", "19", algorithm="hybrid_astar", timeout=30, use_cache=False)
            if searched.status == "ok":
                break
            error = searched.error  # the service's deadline reply, or the gate's own words
            assert error is not None and error.code == "timeout", searched
            assert "still being compiled" in error.message or "deadline passed" in error.message, searched
            waits.append(searched)
        assert searched is not None and searched.status == "ok", searched
        assert served.seen(GATE_OPEN), served.output()[-2000:]
        assert not served.seen("Traceback")
    finally:
        if client is not None:
            client.close()
        served.stop(60)
