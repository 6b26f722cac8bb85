"""The client imports and works without numba, numpy, the planning core or the service: a
subprocess whose import system refuses those modules plans against a live service."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from support.service import running_service

SCRIPT = textwrap.dedent(
    """
    import sys

    BLOCKED = ("numba", "numpy", "corridor.core", "corridor.service", "networkx", "pydantic")

    class Refuse:
        def find_spec(self, name, path=None, target=None):
            if any(name == b or name.startswith(b + ".") for b in BLOCKED):
                raise ImportError(f"{name} is blocked in this test")
            return None

    sys.meta_path.insert(0, Refuse())

    import asyncio
    from corridor.clients import PlannerClient, AsyncPlannerClient

    endpoint = sys.argv[1]
    with PlannerClient("default", connect=endpoint, mode="client", multicast_scouting=False) as client:
        reply = client.plan(13, 19)
        assert reply.status == "ok", reply.error
        assert len(reply.path) > 100 and reply.parts[-1].kind == "entry", reply.parts
        assert client.health().healthy
        assert {s.id for s in client.stations().stations} >= {"13", "19"}
        missing = client.plan(13, 999)
        assert missing.error.code == "unknown_station", missing.error
        from corridor.schemas.vda5050 import order_from_reply
        order = order_from_reply(client.plan(13, 19, poses="none"), "3.0.0", order_id="o")
        assert order["nodes"][-1]["nodeId"] == "19" and len(order["edges"]) == len(order["nodes"]) - 1

    async def main():
        async with AsyncPlannerClient("default", connect=endpoint, mode="client", multicast_scouting=False,
                                      format="json") as ac:
            replies = await asyncio.gather(ac.plan(13, 19), ac.plan("19", "13"))
            assert all(r.status == "ok" for r in replies), [r.error for r in replies]
            return replies

    asyncio.run(main())
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("numba", "numpy") or m.startswith(
        ("corridor.core", "corridor.service")))
    assert loaded == [], loaded
    print("light client ok")
    """
)


def test_client_works_without_numba_numpy_core_or_service():
    with running_service() as (_svc, endpoint):
        result = subprocess.run([sys.executable, "-c", SCRIPT, endpoint], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "light client ok" in result.stdout


def test_the_blocker_really_blocks():
    """The same import hook makes an import of the core fail (so the test above can fail)."""
    probe = SCRIPT.split("import asyncio")[0] + "\nimport corridor.core.plant\n"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert result.returncode != 0 and "blocked in this test" in result.stderr
