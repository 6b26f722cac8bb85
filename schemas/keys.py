"""Wire constants shared by the service, the clients and the benchmarks: the key expressions
``corridor/<plant>/<name>``, the liveliness token, and the Zenoh encodings of the two formats.
See docs/service.md."""

from __future__ import annotations

ROOT = "corridor"
#: Queryable names under ``corridor/<plant>/``, in the order the service declares them.
QUERYABLES: tuple[str, ...] = ("plan", "stations", "plant", "health", "telemetry")
#: Where one RequestRecord per plan request is published (MessagePack).
RECORDS = "telemetry/requests"
#: Liveliness tokens are ``corridor/<plant>/service/<instance>``.
SERVICE = "service"
#: One instance's own plan queryable is ``corridor/<plant>/instance/<instance>/plan``.
INSTANCE = "instance"
#: Fleet state of a plant (``FleetState``, put by a fleet manager; instances answer gets with theirs).
STATE = "state"
#: ``StateApplied`` acknowledgements: ``corridor/<plant>/state/applied/<instance>``.
STATE_APPLIED = "state/applied"
#: The fleet-wide plan cache: ``corridor/<plant>/cache/<instance>`` (``SharedPlan`` samples).
CACHE = "cache"

#: Traffic (docs/traffic.md): the active reservations (a JSON list, read-only queryable), a cancel
#: (query ``{vehicle}``), a vehicle's progress (put ``corridor/<plant>/traffic/progress/<vehicle>``)
#: and the service's notices to a vehicle whose plan a late vehicle's re-timing touched.
RESERVATIONS = "reservations"
TRAFFIC_CANCEL = "traffic/cancel"
TRAFFIC_PROGRESS = "traffic/progress"
TRAFFIC_NOTICE = "traffic/notice"

MSGPACK_ENCODING = "application/msgpack"
JSON_ENCODING = "application/json"


def plant_key(plant: str, name: str) -> str:
    """``corridor/<plant>/<name>`` (``plant`` may be a wildcard such as ``*``)."""
    return f"{ROOT}/{plant}/{name}"


def liveliness_key(plant: str, instance: str) -> str:
    """The liveliness token of ``instance`` serving ``plant`` (``instance`` may be ``*``)."""
    return plant_key(plant, f"{SERVICE}/{instance}")


def instance_key(plant: str, instance: str, name: str = "plan") -> str:
    """``corridor/<plant>/instance/<instance>/<name>``: the queryable of that instance only."""
    return plant_key(plant, f"{INSTANCE}/{instance}/{name}")


def key_expressions(plant: str, instance: str = "<instance>") -> dict[str, str]:
    """Every key expression the service uses for ``plant``: the queryables by name,
    ``records`` and ``liveliness``."""
    keys = {name: plant_key(plant, name) for name in QUERYABLES}
    keys["records"] = plant_key(plant, RECORDS)
    keys["liveliness"] = liveliness_key(plant, instance)
    keys["plan_direct"] = instance_key(plant, instance)
    keys["state"] = plant_key(plant, STATE)
    keys["state_applied"] = plant_key(plant, f"{STATE_APPLIED}/{instance}")
    keys["cache"] = plant_key(plant, f"{CACHE}/{instance}")
    keys["reservations"] = plant_key(plant, RESERVATIONS)
    keys["traffic_cancel"] = plant_key(plant, TRAFFIC_CANCEL)
    keys["traffic_progress"] = plant_key(plant, f"{TRAFFIC_PROGRESS}/*")
    keys["traffic_notice"] = plant_key(plant, f"{TRAFFIC_NOTICE}/<vehicle>")
    return keys


def notice_key(plant: str, vehicle: str) -> str:
    """``corridor/<plant>/traffic/notice/<vehicle>``: where the service tells a vehicle to re-plan."""
    return plant_key(plant, f"{TRAFFIC_NOTICE}/{vehicle}")


def encoding_of(fmt: str) -> str:
    """The Zenoh encoding string of a message in ``fmt`` (``json`` or ``msgpack``)."""
    return JSON_ENCODING if fmt == "json" else MSGPACK_ENCODING
