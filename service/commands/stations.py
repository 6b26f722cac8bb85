"""``corridor stations``: the stations of the plant the running service serves."""

from __future__ import annotations

import argparse
import sys

from .request import add_connection_arguments, connect_client


def run_stations(args: argparse.Namespace) -> int:
    """Ask ``corridor/<plant>/stations``; print a table (or the StationsReply as JSON)."""
    import msgspec

    client = connect_client(args, args.timeout)
    try:
        reply = client.stations()
    finally:
        client.close()
    if reply.status != "ok":
        assert reply.error is not None
        print(f"error: {reply.error.code}: {reply.error.message}", file=sys.stderr)
        return 1
    if args.json:
        sys.stdout.write(msgspec.json.format(msgspec.json.encode(reply), indent=2).decode() + "\n")
        return 0
    print(
        f"plant {reply.plant} (version {reply.plant_version}): {len(reply.stations)} stations, "
        f"answered by {reply.instance}"
    )
    for st in reply.stations:
        name = f"  {st.name}" if st.name else ""
        print(f"{st.id!s:>6}  x {st.x:8.3f}  y {st.y:8.3f}  theta {st.theta:7.4f}  zone {st.zone}{name}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``stations``."""
    p = sub.add_parser("stations", help="the stations of the running service's plant")
    p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the reply")
    p.add_argument("--json", action="store_true", help="print the StationsReply as JSON")
    add_connection_arguments(p)
    p.set_defaults(func=run_stations)
