"""corridor.clients: light clients of the planning service (zenoh + msgspec, no planning core).

``PlannerClient`` (blocking) and ``AsyncPlannerClient`` (asyncio) live in ``corridor.clients.client``;
``corridor.clients.zenoh_cli_codec`` is the zenoh CLI's MessagePack codec plugin.
"""

from __future__ import annotations

from typing import Any

__all__ = ["AsyncPlannerClient", "PlannerClient"]


def __getattr__(name: str) -> Any:
    # Lazy, so the zenoh CLI plugin (which needs only msgspec) does not import the client.
    if name in __all__:
        from . import client

        return getattr(client, name)
    raise AttributeError(name)
