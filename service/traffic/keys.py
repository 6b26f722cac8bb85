"""The traffic keys of one plant (docs/wire.md, *Traffic keys*): ``corridor/<plant>/reservations``
(the active windows, a JSON list), ``traffic/cancel`` (a query ``{vehicle}``: its windows freed),
``traffic/progress/<vehicle>`` (a put: where it is, acted on by every instance: the windows it
left are freed; a vehicle late beyond the margin has its later windows re-timed and every vehicle
that touches gets a notice on ``traffic/notice/<vehicle>``), and
the sweep that drops windows that ended (every ``SWEEP_S`` seconds)."""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from corridor.core.traffic.cells import KEY_OFFSET, KEY_SPAN
from corridor.core.traffic.windows import Window
from corridor.schemas.keys import JSON_ENCODING, notice_key
from corridor.service.reservations import GrantConflict

if TYPE_CHECKING:
    from ..plant_backend import PlantBackend
    from .reserved import TrafficDesk

log = logging.getLogger("corridor.service")

#: Seconds between two sweeps of windows that ended.
SWEEP_S = 5.0


def window_json(w: Window) -> dict[str, Any]:
    """A window as the reservations key lists it (an open end is null)."""
    return {"vehicle": w.vehicle, "resource": w.resource, "start": w.start,
            "end": None if math.isinf(w.end) else w.end, "plan_id": w.plan_id}


@dataclass(frozen=True)
class Timeline:
    """A granted plan's poses (x, y) and their planned times, for progress reports."""

    plan_id: str
    xy: np.ndarray
    t: np.ndarray


class TrafficKeys:
    """Declares and answers the traffic keys of one plant endpoint."""

    def __init__(self, desk: TrafficDesk, backend_of: Callable[[], PlantBackend], keys: dict[str, str]) -> None:
        self.desk = desk
        self.backend_of = backend_of
        self.keys = keys
        self.timelines: dict[str, Timeline] = {}  # vehicle -> its last granted plan on this instance
        self._declared: list[Any] = []
        self._session: Any = None
        self._stop = threading.Event()
        self._sweeper: threading.Thread | None = None

    def remember(self, vehicle: str, plan_id: str, xy: np.ndarray, t: np.ndarray) -> None:
        """A plan granted on this instance: its timeline, for the vehicle's progress reports."""
        self.timelines[vehicle] = Timeline(plan_id, np.asarray(xy, float), np.asarray(t, float))

    def declare(self, session: Any) -> None:
        """Declare the queryables and the progress subscriber; start the sweep."""
        self._session = session
        self._declared = [
            session.declare_queryable(self.keys["reservations"], self._guard(self._on_reservations)),
            session.declare_queryable(self.keys["traffic_cancel"], self._guard(self._on_cancel)),
            session.declare_subscriber(self.keys["traffic_progress"], self._guard(self._on_progress)),
        ]
        self._sweeper = threading.Thread(target=self._sweep, name="traffic-sweep", daemon=True)
        self._sweeper.start()

    def close(self) -> None:
        """Stop the sweep, undeclare, close the store."""
        self._stop.set()
        if self._sweeper is not None:
            self._sweeper.join(timeout=2.0)
        for item in self._declared:
            try:
                item.undeclare()
            except Exception:  # noqa: BLE001 - the session may be closing
                log.debug("traffic: undeclare failed", exc_info=True)
        self._declared = []
        self.desk.store.close()

    @staticmethod
    def _guard(handler):
        def guarded(item: Any) -> None:
            try:
                handler(item)
            except Exception:  # noqa: BLE001 - a bad message never takes the service down
                log.exception("traffic: handling %s failed", getattr(item, "key_expr", "?"))
        return guarded

    def _reply(self, query: Any, body: Any) -> None:
        try:
            query.reply(query.key_expr, json.dumps(body).encode(), encoding=JSON_ENCODING)
        finally:
            query.drop()

    def _on_reservations(self, query: Any) -> None:
        windows = self.desk.store.active(self.desk.plant, time.time())
        self._reply(query, [window_json(w) for w in windows])

    def _on_cancel(self, query: Any) -> None:
        payload = query.payload.to_bytes() if query.payload is not None else b""
        try:
            vehicle = json.loads(payload or b"{}").get("vehicle")
        except (ValueError, AttributeError):
            vehicle = None
        if not isinstance(vehicle, str) or not vehicle:
            self._reply(query, {"status": "error", "error": {"code": "bad_request", "field": "vehicle",
                                                             "message": "a cancel is {\"vehicle\": \"<id>\"}"}})
            return
        freed = self.desk.store.release(self.desk.plant, vehicle)
        self.timelines.pop(vehicle, None)
        self._reply(query, {"status": "ok", "vehicle": vehicle, "released": freed})

    def _sweep(self) -> None:
        while not self._stop.wait(SWEEP_S):
            try:
                self.desk.store.expire(self.desk.plant, time.time() - self.desk.settings.margin_s)
            except Exception:  # noqa: BLE001 - the next sweep tries again
                log.exception("traffic: expiring ended windows failed")

    # -- progress ------------------------------------------------------------------------------
    def _on_progress(self, sample: Any) -> None:
        """Where a vehicle is: its windows ending before that point's planned time plus the margin
        are freed (cells its footprint left before it got there; any instance does it: the store
        is shared), and when it is later than the margin its later windows are re-timed."""
        vehicle = str(sample.key_expr).rsplit("/", 1)[-1]
        body = json.loads(sample.payload.to_bytes())
        planned = self.planned_time(vehicle, body)
        if planned is None:
            return
        self.desk.store.trim(self.desk.plant, vehicle, planned + self.desk.settings.margin_s)
        late = time.time() - planned
        if late > self.desk.settings.margin_s:
            self.retime(vehicle, planned, late)

    def planned_time(self, vehicle: str, body: Any) -> float | None:
        """The planned time of the point a progress report names: ``{t}`` (its ``path.t``) as it
        is; a pose or node: from this instance's timeline of the vehicle's plan (the nearest
        pose) when that plan still holds the cell under the point, else from the shared store
        (the start of the vehicle's first window on that cell, plus the margin: never later)."""
        if isinstance(body, dict) and isinstance(body.get("t"), (int, float)) and math.isfinite(body["t"]):
            return float(body["t"])
        xy = self._reported_xy(body)
        if xy is None:
            return None
        grid = self.desk.grid(self.backend_of())
        i, j = (int(math.floor((v - o) / grid.size)) for v, o in ((xy[0], grid.origin_x), (xy[1], grid.origin_y)))
        cell = grid.name((i + KEY_OFFSET) * KEY_SPAN + (j + KEY_OFFSET))
        held = [w for w in self.desk.store.windows_on(self.desk.plant, [cell], -math.inf)[cell] if w.vehicle == vehicle]
        timeline = self.timelines.get(vehicle)
        if timeline is not None and len(timeline.t) > 0 and any(w.plan_id == timeline.plan_id for w in held):
            k = int(np.argmin(np.hypot(*(timeline.xy - xy).T)))
            return float(timeline.t[k])
        return held[0].start + self.desk.settings.margin_s if held else None

    def _reported_xy(self, body: Any) -> np.ndarray | None:
        """(x, y) of a progress report: ``{x, y, theta}``, ``{node}`` (a plant node) or a VDA 5050 state."""
        if not isinstance(body, dict):
            return None
        if "x" in body and "y" in body:
            return np.array([float(body["x"]), float(body["y"])])
        from corridor.schemas.vda5050_state import StateError

        from ..state_start import state_target

        state = {"lastNodeId": str(body["node"])} if "node" in body else body
        try:
            target = state_target(state, self.backend_of().plant, "progress")
        except StateError:
            return None
        if isinstance(target, str):
            station = self.backend_of().plant.stations[target]
            return np.array([station.pose[0], station.pose[1]])
        return np.array([float(target[0]), float(target[1])])

    def retime(self, vehicle: str, after: float, late: float) -> list[str]:
        """Shift ``vehicle``'s windows from ``after`` on by ``late`` seconds and tell every vehicle
        whose plan that touches (it holds a window on a moved resource starting after the late
        vehicle's old start there and before its new end plus its lateness and the margin: it
        follows closely now, and the late vehicle may fall further behind),
        and when the store refuses the shift (it meets another vehicle's window) that vehicle and
        the late one (they re-plan). Returns the vehicles told."""
        plan_id = self.timelines[vehicle].plan_id if vehicle in self.timelines else ""
        plant, margin = self.desk.plant, self.desk.settings.margin_s
        try:
            moved = self.desk.store.shift(plant, vehicle, after, late)
        except GrantConflict as exc:
            told = [exc.vehicle, vehicle]
            for who in told:
                self.notice(who, f"vehicle {vehicle!r} is {late:.1f} s late and its re-timed windows meet "
                                 f"vehicle {exc.vehicle!r}'s on {exc.resource}: re-plan", plan_id)
            return told
        if vehicle in self.timelines:
            self.timelines[vehicle] = _shifted(self.timelines[vehicle], after, late)
        touched: dict[str, str] = {}
        others = self.desk.store.windows_on(plant, {w.resource for w in moved}, after, exclude_vehicle=vehicle)
        for w in moved:
            old_start = w.start - late if w.start - late >= after else w.start
            for other in others.get(w.resource, []):
                if old_start <= other.start <= w.end + late + margin and other.vehicle not in touched:
                    touched[other.vehicle] = w.resource
        for who, resource in sorted(touched.items()):
            self.notice(who, f"vehicle {vehicle!r} is {late:.1f} s late: its windows were re-timed and now end "
                             f"closer to yours on {resource}: re-plan if you follow it", plan_id)
        return sorted(touched)

    def notice(self, vehicle: str, reason: str, plan_id: str) -> None:
        """Put a notice on ``traffic/notice/<vehicle>``."""
        if self._session is None:
            return
        body = json.dumps({"vehicle": vehicle, "reason": reason, "plan_id": plan_id}).encode()
        self._session.put(notice_key(self.desk.plant, vehicle), body, encoding=JSON_ENCODING)


def _shifted(timeline: Timeline, after: float, by: float) -> Timeline:
    t = timeline.t.copy()
    t[t >= after] += by
    return Timeline(timeline.plan_id, timeline.xy, t)
