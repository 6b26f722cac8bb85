"""A child process of tests/test_reservation_postgres.py: an "instance" granting random windows
into a PostgreSQL reservation store from several threads. Its plan ids carry the window count
(``<prefix>-<k>n<count>``), so a test can tell a whole grant from a partial one.

    python reservation_worker.py URL PREFIX GRANTS THREADS SEED SPAN

prints ``ready``, waits for a line on stdin, then prints ``granted K`` / ``refused K`` per grant
and ``done`` at the end. ``SPAN`` (s) is the time range the windows fall in: small for many
conflicts, large for long grants that mostly succeed."""

from __future__ import annotations

import random
import sys
import threading

from corridor.core.traffic.windows import Window

RESOURCES = [f"corridor C{i}/{i},0" for i in range(12)]


def random_windows(rng: random.Random, vehicle: str, plan_id: str, count: int, span: float) -> list[Window]:
    """``count`` windows of ``vehicle`` on distinct random resources (12 in all, or cells of
    ``count // 12 + 1`` columns when more are asked), starting in [0, span), 5-40 s long."""
    pool = RESOURCES if count <= len(RESOURCES) else [f"{r}/{k}" for r in RESOURCES for k in range(count // 12 + 1)]
    return [Window(vehicle, r, s, s + rng.uniform(5.0, 40.0), plan_id)
            for r, s in ((r, rng.uniform(0.0, span)) for r in rng.sample(pool, count))]


def main(argv: list[str]) -> None:
    url, prefix = argv[0], argv[1]
    grants, threads, seed, span = int(argv[2]), int(argv[3]), int(argv[4]), float(argv[5])
    from corridor.service.reservations.postgres import PostgresStore
    from corridor.service.reservations.store import GrantConflict

    store = PostgresStore(url, application_name=f"corridor-{prefix}")
    out = threading.Lock()
    print("ready", flush=True)
    sys.stdin.readline()

    def run(t: int) -> None:
        rng = random.Random(seed * 1000 + t)
        for k in range(t, grants, threads):
            count = rng.randint(1, 6) if span < 10_000 else 60
            vehicle = f"{prefix}-v{k}"
            windows = random_windows(rng, vehicle, f"{prefix}-{k}n{count}", count, span)
            try:
                store.grant("plant-x", vehicle, windows, min(w.start for w in windows))
                verdict = "granted"
            except GrantConflict:
                verdict = "refused"
            with out:
                print(verdict, k, flush=True)

    workers = [threading.Thread(target=run, args=(t,)) for t in range(threads)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    store.close()
    print("done", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
