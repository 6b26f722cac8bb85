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

MSGPACK_ENCODING = "application/msgpack"
JSON_ENCODING = "application/json"


def plant_key(plant: str, name: str) -> str:
    """``corridor/<plant>/<name>`` (``plant`` may be a wildcard such as ``*``)."""
    return f"{ROOT}/{plant}/{name}"


def liveliness_key(plant: str, instance: str) -> str:
    """The liveliness token of ``instance`` serving ``plant`` (``instance`` may be ``*``)."""
    return plant_key(plant, f"{SERVICE}/{instance}")


def key_expressions(plant: str, instance: str = "<instance>") -> dict[str, str]:
    """Every key expression the service uses for ``plant``: the queryables by name,
    ``records`` and ``liveliness``."""
    keys = {name: plant_key(plant, name) for name in QUERYABLES}
    keys["records"] = plant_key(plant, RECORDS)
    keys["liveliness"] = liveliness_key(plant, instance)
    return keys


def encoding_of(fmt: str) -> str:
    """The Zenoh encoding string of a message in ``fmt`` (``json`` or ``msgpack``)."""
    return JSON_ENCODING if fmt == "json" else MSGPACK_ENCODING
