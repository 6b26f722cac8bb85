"""Both reservation stores pass the same behaviour tests (the embedded one: in process, persisted
in SQLite; PostgreSQL: a real server from tests/support/postgres.py, skipped without it unless
CORRIDOR_CI=1): grant, an overlap refused naming the holder, all-or-nothing, a vehicle's own
standing window truncated by its next plan, release, shift, expire, active, vehicles. The
embedded store keeps every window across a restart."""

from __future__ import annotations

import contextlib
import math
import random
import sys
import threading
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from support.postgres import Server, required_postgres_server

from corridor.core.errors import InputError
from corridor.core.traffic.windows import Window
from corridor.service.reservations import GrantConflict, ReservationStore, open_store
from corridor.service.reservations.embedded import EmbeddedStore

INF = math.inf


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with required_postgres_server() as running:
        yield running


@pytest.fixture(params=["embedded", pytest.param("postgres", marks=pytest.mark.service)])
def store(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[ReservationStore]:
    if request.param == "embedded":
        opened = open_store(None, tmp_path / "reservations.db")
    else:
        opened = open_store(request.getfixturevalue("server").url, None)
    yield opened
    opened.close()


@pytest.fixture
def plant() -> str:
    return f"plant-{uuid.uuid4().hex[:8]}"  # one per test: the PostgreSQL server is the module's


def w(vehicle: str, resource: str, start: float, end: float, plan_id: str = "") -> Window:
    return Window(vehicle, resource, start, end, plan_id)


def test_grant_then_windows_on(store: ReservationStore, plant: str):
    store.grant(plant, "agv-1", [w("agv-1", "C3/1,2", 10, 20, "p1"), w("agv-1", "C3/2,2", 15, INF, "p1")], 10)
    found = store.windows_on(plant, ["C3/1,2", "C3/2,2", "C3/9,9"], 0)
    assert found == {"C3/1,2": [w("agv-1", "C3/1,2", 10, 20, "p1")], "C3/2,2": [w("agv-1", "C3/2,2", 15, INF, "p1")],
                     "C3/9,9": []}
    later = store.windows_on(plant, ["C3/1,2", "C3/2,2"], 20)
    assert later == {"C3/1,2": [], "C3/2,2": [w("agv-1", "C3/2,2", 15, INF, "p1")]}
    assert store.windows_on(plant, ["C3/1,2"], 0, exclude_vehicle="agv-1") == {"C3/1,2": []}
    assert store.windows_on("other-plant", ["C3/1,2"], 0) == {"C3/1,2": []}


def test_overlap_refused_naming_the_holder_and_nothing_changes(store: ReservationStore, plant: str):
    store.grant(plant, "agv-1", [w("agv-1", "C3/1,2", 10, 20)], 10)
    batch = [w("agv-2", "C3/0,2", 5, 12), w("agv-2", "C3/1,2", 19, 25), w("agv-2", "C3/5,5", 0, 3)]
    with pytest.raises(GrantConflict) as refused:
        store.grant(plant, "agv-2", batch, 0)
    assert (refused.value.vehicle, refused.value.resource) == ("agv-1", "C3/1,2")
    assert refused.value.window == w("agv-1", "C3/1,2", 10, 20)
    assert refused.value.requested is not None and refused.value.requested.start == 19
    assert "agv-1" in str(refused.value) and "C3/1,2" in str(refused.value)
    assert store.active(plant, 0) == [w("agv-1", "C3/1,2", 10, 20)]  # all or nothing: agv-2 has none
    # half-open windows: ending at 10 and starting at 20 touch, they do not overlap
    store.grant(plant, "agv-2", [w("agv-2", "C3/1,2", 0, 10), w("agv-2", "C3/1,2", 20, 30)], 0)
    assert [x.vehicle for x in store.windows_on(plant, ["C3/1,2"], 0)["C3/1,2"]] == ["agv-2", "agv-1", "agv-2"]


def test_open_ended_stand_refuses_later_windows_until_truncated(store: ReservationStore, plant: str):
    store.grant(plant, "agv-1", [w("agv-1", "S1/0,0", 10, 30, "p1"), w("agv-1", "S1/1,0", 25, INF, "p1")], 10)
    with pytest.raises(GrantConflict) as refused:
        store.grant(plant, "agv-2", [w("agv-2", "S1/1,0", 1000, 1010)], 1000)
    assert refused.value.vehicle == "agv-1" and refused.value.window.end == INF
    # agv-1's next plan departs at 50; its first window on S1/1,0 starts at 49 (the time margin)
    store.grant(plant, "agv-1", [w("agv-1", "S1/1,0", 49, 55, "p2"), w("agv-1", "S2/0,0", 54, INF, "p2")], 50)
    assert store.active(plant, 0) == [w("agv-1", "S1/0,0", 10, 30, "p1"), w("agv-1", "S1/1,0", 25, 49, "p1"),
                                      w("agv-1", "S1/1,0", 49, 55, "p2"), w("agv-1", "S2/0,0", 54, INF, "p2")]
    store.grant(plant, "agv-2", [w("agv-2", "S1/1,0", 1000, 1010)], 1000)
    assert store.vehicles(plant) == {"agv-1": w("agv-1", "S2/0,0", 54, INF, "p2"),
                                     "agv-2": w("agv-2", "S1/1,0", 1000, 1010)}


def test_truncate_drops_own_windows_starting_after_it(store: ReservationStore, plant: str):
    store.grant(plant, "agv-1", [w("agv-1", "a", 10, 20), w("agv-1", "b", 30, 40), w("agv-1", "c", 50, INF)], 10)
    store.grant(plant, "agv-1", [w("agv-1", "d", 35, INF, "p2")], 35)
    assert store.active(plant, 0) == [w("agv-1", "a", 10, 20), w("agv-1", "b", 30, 35), w("agv-1", "d", 35, INF, "p2")]


def test_bad_batches_are_refused_before_any_change(store: ReservationStore, plant: str):
    with pytest.raises(InputError) as bad:
        store.grant(plant, "agv-1", [w("agv-1", "a", 0, 1), w("agv-9", "b", 0, 1)], 0)
    assert bad.value.field == "windows[1].vehicle" and bad.value.value == "agv-9"
    with pytest.raises(InputError) as bad:
        store.grant(plant, "agv-1", [w("agv-1", "a", 5, 5)], 0)
    assert bad.value.field == "windows[0]"
    with pytest.raises(GrantConflict) as own:
        store.grant(plant, "agv-1", [w("agv-1", "a", 0, 10), w("agv-1", "a", 9, 12)], 0)
    assert own.value.vehicle == "agv-1"
    assert store.active(plant, -INF) == []


def test_release_all_or_from_a_time(store: ReservationStore, plant: str):
    store.grant(plant, "agv-1", [w("agv-1", "a", 10, 20), w("agv-1", "b", 15, 40), w("agv-1", "c", 30, INF)], 10)
    store.grant(plant, "agv-2", [w("agv-2", "x", 10, 20)], 10)
    assert store.release(plant, "agv-1", after=25) == 2  # b cut at 25, c dropped
    assert store.active(plant, 0) == [w("agv-1", "a", 10, 20), w("agv-1", "b", 15, 25), w("agv-2", "x", 10, 20)]
    assert store.release(plant, "agv-1") == 2
    assert store.release(plant, "agv-1") == 0
    assert store.active(plant, 0) == [w("agv-2", "x", 10, 20)]


def test_shift_re_times_a_late_vehicle_or_refuses_and_changes_nothing(store: ReservationStore, plant: str):
    store.grant(plant, "agv-1", [w("agv-1", "a", 10, 20), w("agv-1", "b", 20, 30), w("agv-1", "c", 28, INF)], 10)
    store.grant(plant, "agv-2", [w("agv-2", "b", 35.5, 50)], 35.5)
    # a spans 19: it ends 5 s later; b and c start after 19: they move 5 s later
    assert store.shift(plant, "agv-1", 19, 5) == [w("agv-1", "a", 10, 25), w("agv-1", "b", 25, 35),
                                                  w("agv-1", "c", 33, INF)]
    before = store.active(plant, 0)
    with pytest.raises(GrantConflict) as refused:
        store.shift(plant, "agv-1", 19, 6)  # b would end at 36, into agv-2's window
    assert (refused.value.vehicle, refused.value.resource) == ("agv-2", "b")
    assert store.active(plant, 0) == before
    with pytest.raises(InputError) as bad:
        store.shift(plant, "agv-1", 19, -1)
    assert bad.value.field == "by"


def test_expire_and_active(store: ReservationStore, plant: str):
    store.grant(plant, "agv-1", [w("agv-1", "a", 10, 20), w("agv-1", "b", 20, 30), w("agv-1", "c", 30, INF)], 10)
    store.grant(plant, "agv-2", [w("agv-2", "a", 0, 5)], 0)
    assert [x.resource for x in store.active(plant, 25)] == ["b", "c"]
    assert store.expire(plant, 20) == 2
    assert store.expire(plant, 20) == 0
    assert store.active(plant, 0) == [w("agv-1", "b", 20, 30), w("agv-1", "c", 30, INF)]
    assert store.vehicles(plant) == {"agv-1": w("agv-1", "c", 30, INF)}


def test_concurrent_grants_from_threads_never_overlap(store: ReservationStore, plant: str):
    """8 threads grant 400 random overlapping batches: the granted windows are disjoint per
    resource and each grant is whole; some are refused (the test can fail)."""
    refused = []

    def run(t: int) -> None:
        rng = random.Random(t)
        for k in range(t, 400, 8):
            vehicle = f"v{k}"
            batch = [w(vehicle, f"r{r}", s, s + rng.uniform(1, 10), f"p{k}n{n}")
                     for n in [rng.randint(1, 4)] for r, s in zip(rng.sample(range(6), n), [rng.uniform(0, 300)] * n,
                                                                    strict=True)]
            try:
                store.grant(plant, vehicle, batch, 0)
            except GrantConflict:
                refused.append(k)

    threads = [threading.Thread(target=run, args=(t,)) for t in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    granted = store.active(plant, -INF)
    assert 0 < len(refused) < 400
    by_resource: dict[str, list[Window]] = {}
    for x in granted:
        by_resource.setdefault(x.resource, []).append(x)
    for lst in by_resource.values():
        lst.sort(key=lambda x: x.start)
        assert all(a.end <= b.start for a, b in zip(lst, lst[1:], strict=False))
    per_plan: dict[str, int] = {}
    for x in granted:
        per_plan[x.plan_id] = per_plan.get(x.plan_id, 0) + 1
    assert all(n == int(p.split("n")[1]) for p, n in per_plan.items())
    assert len(per_plan) == 400 - len(refused)


def test_embedded_restart_keeps_every_window(tmp_path: Path):
    path = tmp_path / "state" / "reservations.db"
    first = EmbeddedStore(path)
    first.grant("p", "agv-1", [w("agv-1", "a", 10, 20, "p1"), w("agv-1", "b", 15, INF, "p1")], 10)
    first.grant("p", "agv-2", [w("agv-2", "a", 20, 30, "p2")], 20)
    first.grant("q", "agv-1", [w("agv-1", "a", 1.25, 2.5, "p3")], 0)
    first.shift("p", "agv-2", 0, 1.5)
    first.release("q", "agv-1")
    granted = first.active("p", -INF)
    first.close()
    again = open_store(f"sqlite:///{path}", None)
    assert again.active("p", -INF) == granted and again.active("q", -INF) == []
    assert granted[1].end == INF
    with pytest.raises(GrantConflict):  # the restored windows still refuse overlaps
        again.grant("p", "agv-3", [w("agv-3", "b", 100, 110)], 100)
    again.close()


def test_open_store_names_a_bad_url(tmp_path: Path):
    for url in ("mysql://x", "sqlite:///"):
        with pytest.raises(InputError) as bad:
            open_store(url, None)
        assert bad.value.field == "reservations" and bad.value.value == url
    assert isinstance(open_store(None, None), EmbeddedStore)  # in memory only


def test_postgres_url_without_psycopg_is_a_clear_error(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setitem(sys.modules, "psycopg", None)  # import psycopg raises ImportError
    with pytest.raises(InputError) as bad:
        open_store("postgresql://corridor@127.0.0.1:5432/corridor", None)
    assert bad.value.field == "reservations" and "corridor[reservations]" in bad.value.message


def test_progress_trims_the_windows_a_vehicle_left(store: ReservationStore, plant: str):
    store.grant(plant, "agv-1", [w("agv-1", "A/0,0", 0, 10, "p"), w("agv-1", "A/1,0", 5, 15, "p"),
                                 w("agv-1", "A/2,0", 12, INF, "p")], 0)
    store.grant(plant, "agv-2", [w("agv-2", "B/0,0", 0, 8, "q")], 0)
    assert store.trim(plant, "agv-1", 10) == 1  # it passed the point planned at 10: A/0,0 is free
    assert store.windows_on(plant, ["A/0,0", "A/1,0", "A/2,0", "B/0,0"], 0) == {
        "A/0,0": [], "A/1,0": [w("agv-1", "A/1,0", 5, 15, "p")], "A/2,0": [w("agv-1", "A/2,0", 12, INF, "p")],
        "B/0,0": [w("agv-2", "B/0,0", 0, 8, "q")]}  # another vehicle's window stays
    store.grant(plant, "agv-3", [w("agv-3", "A/0,0", 1, 9, "r")], 1)  # the freed window is grantable
    assert store.trim(plant, "agv-1", 1e12) == 1  # its open-ended stand is never trimmed
    assert store.trim(plant, "nobody", 100) == 0


def test_a_grant_checks_where_the_vehicle_stands(store: ReservationStore, plant: str):
    from corridor.service.reservations import StaleGrant

    store.grant(plant, "agv-1", [w("agv-1", "A/0,0", 0, INF, "p1")], 0, standing=None)
    with pytest.raises(StaleGrant) as refused:  # a re-sent request scheduled before p1 went in
        store.grant(plant, "agv-1", [w("agv-1", "A/0,0", 0, 5, "p2"), w("agv-1", "A/1,0", 5, INF, "p2")], 0,
                    standing=None)
    assert (refused.value.expected, refused.value.found) == (None, "p1")
    assert store.active(plant, 0) == [w("agv-1", "A/0,0", 0, INF, "p1")]  # nothing changed
    store.grant(plant, "agv-1", [w("agv-1", "A/0,0", 2, 5, "p2"), w("agv-1", "A/1,0", 5, INF, "p2")], 2,
                standing="p1")
    assert {x.plan_id for x in store.active(plant, 0)} == {"p1", "p2"}


def test_two_grants_for_one_vehicle_from_one_stand_only_one_goes_in(store: ReservationStore, plant: str):
    from corridor.service.reservations import StaleGrant

    store.grant(plant, "agv-1", [w("agv-1", "S/0,0", 0, INF, "p0")], 0)
    outcomes: list[str] = []

    def one(k: int) -> None:
        try:
            plan = [w("agv-1", "S/0,0", 10, 12, f"p{k}"), w("agv-1", f"G/{k},0", 12, INF, f"p{k}")]
            store.grant(plant, "agv-1", plan, 10, standing="p0")
            outcomes.append(f"p{k}")
        except StaleGrant:
            outcomes.append("stale")

    threads = [threading.Thread(target=one, args=(k,)) for k in range(1, 7)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(30)
    granted = [o for o in outcomes if o != "stale"]
    assert len(outcomes) == 6 and len(granted) == 1
    assert {x.plan_id for x in store.active(plant, 11)} == {granted[0]}


def test_windows_on_matches_every_window_held_as_stands_come_and_go(store: ReservationStore, plant: str):
    """Reads of the open-ended windows only (``after`` past every finite end: the stand check) and
    of all windows answer what the store holds, as vehicles come to stand, plan on and leave."""
    rng = random.Random(5)
    cells = [f"A/{i},0" for i in range(12)]
    t, granted, refused = 0.0, 0, 0
    for step in range(60):
        vehicle = f"agv{rng.randrange(4)}"
        t += 5.0
        if step % 7 == 6:
            store.release(plant, vehicle)
        else:
            lo = rng.randrange(len(cells) - 2)
            path = cells[lo:lo + 3]
            plan = [w(vehicle, c, t + i, t + i + 1.5, f"p{step}") for i, c in enumerate(path[:-1])]
            plan.append(w(vehicle, path[-1], t + 2, INF, f"p{step}"))
            try:
                store.grant(plant, vehicle, plan, truncate_at=t)
                granted += 1
            except GrantConflict:
                refused += 1
        held = store.active(plant, -1e308)
        for after in (-INF, 0.0, t, t + 3.0, t + 1e6, 1e300):
            for exclude in (None, vehicle):
                want = {c: sorted((x for x in held if x.resource == c and x.end > after and x.vehicle != exclude),
                                  key=lambda x: x.start) for c in cells}
                assert store.windows_on(plant, cells, after, exclude_vehicle=exclude) == want, (step, after)
    assert granted > 20 and refused > 0
    if isinstance(store, EmbeddedStore):
        assert store.windows_on(plant, cells, INF) == {c: [] for c in cells}


def test_embedded_restart_keeps_every_window_after_grants_shifts_trims_and_releases(tmp_path: Path):
    """Each change writes only the rows it changes; a restart (and a kill: every change is its
    own committed transaction before the call returns) reads back exactly the windows held."""
    path = tmp_path / "reservations.db"
    store = EmbeddedStore(path)
    rng = random.Random(11)
    cells = [f"A/{i},0" for i in range(10)]
    t = 0.0
    for step in range(80):
        vehicle = f"agv{rng.randrange(3)}"
        t += 4.0
        action = step % 9
        if action == 8:
            store.release(plant="p", vehicle=vehicle, after=t + 1.0 if step % 2 else None)
        elif action == 7:
            with contextlib.suppress(GrantConflict):
                store.shift("p", vehicle, t, 0.5)
        elif action == 6:
            store.trim("p", vehicle, t)
        else:
            lo = rng.randrange(len(cells) - 3)
            plan = [w(vehicle, c, t + i, t + i + 1.5, f"p{step}") for i, c in enumerate(cells[lo:lo + 3])]
            plan.append(w(vehicle, cells[lo + 3], t + 3, INF, f"p{step}"))
            with contextlib.suppress(GrantConflict):
                store.grant("p", vehicle, plan, truncate_at=t)
        if step % 20 == 19:
            held = store.active("p", -INF)
            store.close()
            store = EmbeddedStore(path)
            assert store.active("p", -INF) == held, step
    assert store.active("p", -INF)
    store.close()
