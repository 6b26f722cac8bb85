"""A cold ``corridor serve`` (empty numba cache) gets ready and answers plans while its compile
helper still compiles the kernels no first plan needs, and the plans after that helper finished
are the same plans."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from support.logged_process import start_logged

CORRIDOR = Path(sys.executable).with_name("corridor")


_TRAFFIC_COMPILES = """
from numba.core import event
names = []
class Compiles(event.Listener):
    def on_start(self, ev):
        names.append(ev.data["dispatcher"].py_func.__module__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Compiles())
from corridor.core.traffic.schedule import warm
warm()
print(sum(name.startswith("corridor.core.traffic") for name in names))
"""


def helper_traffic_kernels_load(env: dict[str, str]) -> bool:
    """True when a fresh process loads the traffic scheduler's cell kernels from the numba cache
    of ``env`` (compiles none of them)."""
    result = subprocess.run([sys.executable, "-c", _TRAFFIC_COMPILES], capture_output=True, text=True, env=env,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip().splitlines()[-1] == "0"


def _poses(reply) -> np.ndarray:
    return np.column_stack([reply.path.x, reply.path.y, reply.path.theta, reply.path.gear])


def _plant_without_snapshot(tmp_path: Path) -> Path:
    """The default plant copied (its map by absolute path) where no prepared-leg snapshot is."""
    import yaml

    from corridor.core.plant.load import default_plant_path

    source = default_plant_path()
    doc = yaml.safe_load(source.read_text())
    doc["map"] = str(source.parent / doc["map"])
    plant = tmp_path / "plant.yaml"
    plant.write_text(yaml.safe_dump(doc))
    return plant


@pytest.mark.service
@pytest.mark.parametrize("snapshot", [True, False], ids=["prepared-legs", "no-snapshot"])
def test_cold_serve_answers_before_the_background_compile_and_the_same_after(tmp_path, snapshot: bool) -> None:
    """With the shipped prepared-leg snapshot the service is ready before the search kernel is
    compiled (``first_answer``); without one, once the helper has cached it (``precompile``)."""
    from support.service import free_port

    from corridor.clients.client import PlannerClient

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    argv = [str(CORRIDOR), "serve", "-l", endpoint, "--no-multicast-scouting"]
    if not snapshot:
        argv += ["--plant", str(_plant_without_snapshot(tmp_path))]
    served = start_logged(argv, env)
    client = None
    try:
        assert served.ready.wait(900), served.output()[-3000:]
        text = served.output()
        split = "prepared legs beside every plant" if snapshot else "compiles the kernels no first plan needs"
        assert 0 <= text.find(split) < text.find(" ready in "), text  # ready without waiting for the whole helper
        before_ready = text[: text.find(" ready in ")]
        assert "compiling numba kernel core.traffic." not in before_ready, before_ready  # the helper's, later
        client = PlannerClient("default", connect=endpoint, multicast_scouting=False, timeout=120.0)
        first = client.plan(13, 19, algorithm="roadmap", timeout=30.0)
        assert first.status == "ok", first.error
        assert served.wait_for("helper compiled its kernels", 600), served.output()[-3000:]
        time.sleep(0.5)  # the background preparation loads the complete backward search now
        again = client.plan(13, 19, algorithm="roadmap", timeout=30.0, use_cache=False)
        assert again.status == "ok", again.error
        assert not again.cache_hit and len(first.path.x) > 10
        assert np.array_equal(_poses(first), _poses(again))
        assert not served.seen("compiling numba kernel core.field_search.expand_all"), (
            "the background preparation compiled the complete backward search the helper caches"
        )
        assert helper_traffic_kernels_load(env), "the helper left the traffic kernels uncached"
    finally:
        if client is not None:
            client.close()
        served.stop(30)
    assert not served.seen("Traceback")
