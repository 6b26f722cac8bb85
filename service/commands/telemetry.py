"""``corridor telemetry``: request counts, latencies and cache use of a running instance."""

from __future__ import annotations

import argparse
import sys

from .health import add_instance_argument
from .request import add_connection_arguments, connect_client


def summary_lines(summary: object) -> list[str]:
    """A human form of a TelemetrySummary."""
    s = summary  # a TelemetrySummary
    lines = [
        f"plant {s.plant} (version {s.plant_version}) on {s.instance}, up {s.uptime_s:.0f} s: "
        f"{s.requests} requests, {s.replies} replies ({s.hits} hits, {s.misses} misses, {s.errors} errors), "
        f"{s.in_flight} in flight, hit ratio {s.hit_ratio:.2f}"
    ]
    for algo in s.algorithms:
        t = algo.total
        lines.append(
            f"  {algo.algorithm:<12} {algo.replies} replies, total p50 {t.p50_ms:.1f} ms, p95 {t.p95_ms:.1f} ms, "
            f"p99 {t.p99_ms:.1f} ms, max {t.max_ms:.1f} ms"
        )
    if s.errors_by_code:
        lines.append("  errors: " + ", ".join(f"{code} {n}" for code, n in sorted(s.errors_by_code.items())))
    c = s.cache
    lines.append(
        f"  plan cache {c.entries} entries, {c.bytes} B, {c.hits} hits, {c.misses} misses; "
        f"leg cache {c.leg_entries} entries, {c.leg_hits} hits, {c.leg_misses} misses"
    )
    if s.queries:
        lines.append("  queries: " + ", ".join(f"{name} {n}" for name, n in sorted(s.queries.items())))
    return lines


def run_telemetry(args: argparse.Namespace) -> int:
    """Ask ``corridor/<plant>/telemetry``; print a summary (or the TelemetrySummary as JSON)."""
    import msgspec

    client = connect_client(args, args.timeout)
    try:
        summary = client.telemetry(instance=args.instance or None)
    finally:
        client.close()
    if summary.status != "ok":
        assert summary.error is not None
        print(f"error: {summary.error.code}: {summary.error.message}", file=sys.stderr)
        return 1
    if args.json:
        sys.stdout.write(msgspec.json.format(msgspec.json.encode(summary), indent=2).decode() + "\n")
    else:
        print("\n".join(summary_lines(summary)))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``telemetry``."""
    p = sub.add_parser("telemetry", help="request counts, latencies and cache use of a running instance")
    p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the reply")
    p.add_argument("--json", action="store_true", help="print the TelemetrySummary as JSON")
    add_instance_argument(p)
    add_connection_arguments(p)
    p.set_defaults(func=run_telemetry)
