"""Measure ``corridor serve`` start-up as a user sees it: spawn to first log line, to the ready
line and to the first answered plan (13 -> 19, roadmap), with an empty numba cache (cold) or the
one left by the previous run (warm). ``python -m corridor.tools.startup_probe [--runs N]``."""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def measure(cache_dir: str, *, timeout: float = 600.0, echo: bool = False) -> dict[str, float]:
    """One start of ``corridor serve`` with NUMBA_CACHE_DIR=cache_dir: seconds from spawn to the
    first log line, to the ready line and to the first ok plan reply (13 -> 19, roadmap)."""
    from corridor.clients.client import PlannerClient

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    corridor = Path(sys.executable).with_name("corridor")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    began = time.perf_counter()
    proc = subprocess.Popen(
        [str(corridor), "serve", "-l", endpoint, "--no-multicast-scouting"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    marks: dict[str, float] = {}

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            now = time.perf_counter() - began
            marks.setdefault("first_line_s", now)
            if " ready in " in line:
                marks.setdefault("ready_s", now)
            if echo:
                sys.stderr.write(f"[{now:6.2f}] {line}")

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    try:
        while time.perf_counter() - began < timeout and proc.poll() is None:
            try:
                with PlannerClient("default", connect=endpoint, multicast_scouting=False, timeout=timeout) as client:
                    reply = client.plan(13, 19, algorithm="roadmap", timeout=30.0)
                if reply.status == "ok":
                    marks["first_plan_s"] = time.perf_counter() - began
                    break
            except Exception:  # noqa: BLE001 - nothing listens yet
                time.sleep(0.05)
    finally:
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
        reader.join(5)
    return marks


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3, help="cold starts (each with a fresh numba cache)")
    parser.add_argument("--echo", action="store_true", help="print the service's log with timestamps")
    args = parser.parse_args()
    for run in range(args.runs):
        with tempfile.TemporaryDirectory(prefix="corridor-numba-") as cache:
            cold = measure(cache, echo=args.echo)
            warm = measure(cache, echo=args.echo)
        print(
            f"run {run + 1}: cold " + ", ".join(f"{k} {v:.1f}" for k, v in cold.items())
            + "; warm " + ", ".join(f"{k} {v:.1f}" for k, v in warm.items()),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
