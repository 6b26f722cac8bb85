"""Interleaved A/B of two builds' ``corridor serve`` on uncached plans (issue 23, a thin boundary).

``python -m corridor.tools.ab_uncached A_PYTHON B_PYTHON [--plant default|warehouse] [--roadmap-pairs N]``:
for each shipped plant one service of each build (each build's own Python, e.g. two worktrees'
``.venv/bin/python``), prepared before ready; every query is sent to A and B alternately (which
goes first flips each time), so both see the same load. Without ``--roadmap-pairs`` the queries
are ``corridor bench service --uncached --quick``'s (station pairs and pose -> station, three
algorithms); with it, N roadmap station pairs only. Prints per-phase medians of each build and
how many replies are equal in content (every field but ``timing`` and ``instance``; an empty
``profile`` read as ``vehicle``): byte for
byte, and with the metrics' sums (``length``, ``heading_change``) to ``SUM_REL_TOL`` (a build
that adds them up in another order, e.g. by parts, differs in their last bits).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import threading
from pathlib import Path
from typing import Any

import msgspec

from corridor.schemas.keys import plant_key

from .bench_service import _percentile, client_session
from .bench_uncached import ALGORITHMS, SERVICE_PHASES, _one, _queries, _split, shipped_plants
from .processes import free_port, stop_process

COLUMNS = ("total", "plan", "overhead", "decode", "queue", *SERVICE_PHASES, "remainder")
#: How far the metrics' sums of two equal replies may be apart, relative.
SUM_REL_TOL = 1e-9


def _start(python: str, endpoint: str, plant: Path) -> subprocess.Popen:
    env = dict(os.environ, CORRIDOR_PREPARE="before_ready", CORRIDOR_INSTANCE_ID="ab")
    command = [python, "-m", "corridor.service.cli", "serve", "--listen", endpoint, "--no-multicast",
               "--plant", str(plant)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    assert proc.stdout is not None
    for line in proc.stdout:
        if " ready in " in line:
            threading.Thread(target=proc.stdout.read, daemon=True).start()  # keep the pipe drained
            return proc
    raise RuntimeError(f"{python}: corridor serve exited with {proc.wait()} before 'ready'")


def _content(reply: Any) -> bytes:
    """The reply without ``timing`` and ``instance``; an older service's empty ``profile`` read as
    its ``vehicle`` (docs/wire.md), so a build before the field compares equal."""
    return msgspec.json.encode(msgspec.structs.replace(reply, timing=None, instance=None,
                                                       profile=reply.profile or reply.vehicle))


def _close(a: Any, b: Any) -> bool:
    """Equal in content but for the metrics' sums, which are within ``SUM_REL_TOL``."""
    ma, mb = a.metrics, b.metrics
    if ma is None or mb is None:
        return _content(a) == _content(b)
    sums = ("length", "heading_change")
    if not all(math.isclose(getattr(ma, n), getattr(mb, n), rel_tol=SUM_REL_TOL, abs_tol=1e-12) for n in sums):
        return False
    same = msgspec.structs.replace(mb, length=ma.length, heading_change=ma.heading_change)
    return _content(a) == _content(msgspec.structs.replace(b, metrics=same))


def _plant_ab(builds: dict[str, str], label: str, path: Path, roadmap_pairs: int) -> None:
    from corridor.core.plant import load_plant

    plant = load_plant(path)
    if roadmap_pairs:
        ids = [int(s) if str(s).isdigit() else s for s in plant.stations]
        pairs = [(a, b) for a in ids for b in ids if a != b]
        queries = [("station pair", a, b, "roadmap") for a, b in pairs[:: max(1, len(pairs) // roadmap_pairs)]]
    else:
        queries = [(kind, s, g, alg) for kind, s, g in _queries(plant, True, 23) for alg in ALGORITHMS]
    procs: dict[str, subprocess.Popen] = {}
    try:
        sessions = {}
        for name, python in builds.items():
            endpoint = f"tcp/127.0.0.1:{free_port()}"
            procs[name] = _start(python, endpoint, path)
            sessions[name] = client_session(endpoint)
        key = plant_key(plant.name, "plan")
        for _kind, start, goal, algorithm in queries[:5]:  # warm-up, not counted
            for name in builds:
                _one(sessions[name], key, start, goal, algorithm)
        rows: dict[tuple[str, str, str], list[tuple[dict, Any]]] = {}
        order = list(builds)
        for kind, start, goal, algorithm in queries:
            order.reverse()
            for name in order:
                reply = _one(sessions[name], key, start, goal, algorithm)
                rows.setdefault((name, kind, algorithm), []).append((_split(reply), reply))
        for session in sessions.values():
            session.close()
    finally:
        for proc in procs.values():
            stop_process(proc)
    first, second = list(builds)
    paired = [(a, b) for k in rows if k[0] == first for (_, a), (_, b) in zip(rows[k], rows[(second, *k[1:])],
                                                                              strict=True)]
    same = sum(_content(a) == _content(b) for a, b in paired)
    close = sum(_close(a, b) for a, b in paired)
    print(f"\n{label}: {same} of {len(queries)} replies equal in content byte for byte, {close} with the metrics' "
          f"sums to {SUM_REL_TOL:g} relative; load average {os.getloadavg()[0]:.2f}")
    print("| build | requests | algorithm | ok | " + " | ".join(COLUMNS) + " | overhead p99 |")
    print("|---|---|---|---:|" + "---:|" * (len(COLUMNS) + 1))
    for (name, kind, algorithm), got in sorted(rows.items(), key=lambda kv: (kv[0][1], kv[0][2], kv[0][0])):
        ok = [split for split, reply in got if reply.status == "ok"]
        meds = " | ".join(f"{statistics.median(r[c] for r in ok):.3f}" for c in COLUMNS) if ok else ""
        p99 = _percentile([r["overhead"] for r in ok], 0.99)
        print(f"| {name} | {kind} | {algorithm} | {len(ok)}/{len(got)} | {meds} | {p99:.3f} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m corridor.tools.ab_uncached", description=__doc__)
    parser.add_argument("a_python", help="the Python of build A (its venv)")
    parser.add_argument("b_python", help="the Python of build B")
    parser.add_argument("--plant", choices=["default", "warehouse"], help="one shipped plant (default: both)")
    parser.add_argument("--roadmap-pairs", type=int, default=0, help="only N roadmap station pairs")
    args = parser.parse_args(argv)
    builds = {"A": args.a_python, "B": args.b_python}
    print(f"load average at the start: {os.getloadavg()[0]:.2f}")
    for label, path in shipped_plants():
        if args.plant in (None, label):
            _plant_ab(builds, label, path, args.roadmap_pairs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
