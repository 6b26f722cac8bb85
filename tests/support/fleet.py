"""Helpers of the fleet tests: a Zenoh router in its own process (a Python session in router
mode, as ``corridor bench fleet`` starts one) and in-process instances connected to it."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator

from .service import free_port

ROUTER_CODE = """
import signal, sys, zenoh
config = zenoh.Config()
config.insert_json5("mode", '"router"')
config.insert_json5("listen/endpoints", '["tcp/127.0.0.1:%s"]' % sys.argv[1])
config.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(config)
print("router ready", flush=True)
signal.sigwait([signal.SIGTERM, signal.SIGINT])
session.close()
"""


@contextlib.contextmanager
def zenoh_router() -> Iterator[str]:
    """A Zenoh router on a free loopback port; yields its endpoint."""
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-c", ROUTER_CODE, str(port)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().startswith("router ready")
        yield f"tcp/127.0.0.1:{port}"
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
