"""Start-up visibility: ``corridor warm`` fills the numba cache, a compiled kernel is logged as it
starts compiling, and ``corridor serve`` logs before each slow phase with the elapsed seconds."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

CORRIDOR = Path(sys.executable).with_name("corridor")


def test_compile_log_names_a_kernel_as_it_compiles(caplog) -> None:
    from numba import njit

    from corridor.service.startup_log import compile_log, summary

    @njit
    def add_one(x):
        return x + 1

    log = logging.getLogger("corridor.test.startup")
    with caplog.at_level(logging.INFO, logger="corridor.test.startup"), compile_log(log) as stats:
        assert add_one(41) == 42
        assert add_one(1) == 2  # already compiled: no second line
    lines = [r.getMessage() for r in caplog.records if "compiling numba kernel" in r.getMessage()]
    assert len(lines) == 1 and "add_one" in lines[0]
    assert len(stats.kernels) == 1 and stats.seconds > 0
    assert "compiled 1 numba kernels" in summary(stats, 1.0, "warm")


def test_warm_fills_the_numba_cache_and_logs_each_plan() -> None:
    cache = os.environ.get("NUMBA_CACHE_DIR")
    result = subprocess.run(
        [str(CORRIDOR), "warm", "--from", "13", "--to", "19"], capture_output=True, text=True, timeout=900
    )
    assert result.returncode == 0, result.stderr
    for step in ("[1/4] plan 13 -> 19 with roadmap", "with waypoint", "with hybrid_astar", "roadmap + obstacle"):
        assert step in result.stderr
    assert "corridor.warm: warm in " in result.stderr and "Traceback" not in result.stderr
    if cache:  # the kernels are in this cache now (compiled here or by an earlier run)
        assert any(Path(cache).rglob("hybrid_astar.search_kernel-*.nbi"))


def test_serve_logs_each_slow_phase_with_elapsed_seconds() -> None:
    from support.service import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(
        [str(CORRIDOR), "serve", "-l", endpoint, "--no-multicast-scouting"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines: list[str] = []
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if " ready in " in line:
                break
    finally:
        proc.terminate()
        proc.wait(30)
    text = "".join(lines)
    assert " ready in " in text, text[-2000:]
    phases = ["starting: importing zenoh", "loading plant default_plant.yaml", "numba kernels: one plan", "warm in"]
    positions = [text.find(phase) for phase in phases]
    assert all(p >= 0 for p in positions) and positions == sorted(positions), text
    assert all("[+" in line and " s] corridor." in line for line in lines if " INFO " in line)
