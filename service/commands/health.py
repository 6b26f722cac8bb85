"""``corridor health``: ask ``corridor/<plant>/health``; exit 0 when healthy, 1 otherwise.

With ``--instance ID`` (default ``$CORRIDOR_INSTANCE_ID``, so a container's health check asks its
own instance) only that instance answers (``?instance=ID``); the output names the instance that
answered either way."""

from __future__ import annotations

import argparse
import os
import sys

from .request import add_connection_arguments, open_client


def run_health(args: argparse.Namespace) -> int:
    """One health query; prints one line (or the reply as JSON with --json)."""
    import msgspec

    try:
        client = open_client(args, args.timeout)
    except Exception as exc:  # noqa: BLE001 - e.g. nothing listens at --connect yet
        from corridor.service.settings import zenoh_error_text

        print(f"unhealthy: cannot open a Zenoh session: {zenoh_error_text(exc)}", file=sys.stderr)
        return 1
    try:
        reply = client.health(timeout=args.timeout, instance=args.instance or None)
    finally:
        client.close()
    if args.json:
        print(msgspec.json.encode(reply).decode())
    if reply.status == "ok" and reply.healthy:
        if not args.json:
            print(
                f"healthy: plant {reply.plant} (version {reply.plant_version}) on {reply.instance}, "
                f"up {reply.uptime_s:.0f} s, {reply.workers} workers, queue {reply.queue_depth}/"
                f"{reply.queue_capacity}, in flight {reply.in_flight}"
            )
        return 0
    if not args.json:
        why = reply.error.message if reply.error is not None else f"state {reply.state}"
        print(f"unhealthy: {why}", file=sys.stderr)
    return 1


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``health``."""
    p = sub.add_parser("health", help="exit 0 if the service answers healthy, else 1")
    p.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for the reply")
    p.add_argument("--json", action="store_true", help="print the HealthReply as JSON")
    add_instance_argument(p)
    add_connection_arguments(p)
    p.set_defaults(func=run_health)


def add_instance_argument(p: argparse.ArgumentParser) -> None:
    """``--instance ID``: ask only that instance (default ``$CORRIDOR_INSTANCE_ID``)."""
    p.add_argument(
        "--instance",
        default=os.environ.get("CORRIDOR_INSTANCE_ID") or None,
        metavar="ID",
        help="ask only this instance (its liveliness-token id; default $CORRIDOR_INSTANCE_ID)",
    )
