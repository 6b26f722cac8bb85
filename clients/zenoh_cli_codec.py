"""MessagePack codec plugin for the public zenoh CLI (``pip install zenoh-cli``).

Registered through the entry points ``zenoh_cli.codecs.encoders`` / ``zenoh_cli.codecs.decoders``
under the name ``msgpack``; zenoh-cli calls ``encoder(key, value: str) -> bytes`` and
``decoder(key, value: bytes) -> str``. The encoder takes JSON text (``-v '{"start": 13, ...}'``)
and sends MessagePack; the decoder prints MessagePack replies as one line of JSON:

    zenoh get -s corridor/default/plan -v '{"start": 13, "goal": 19}' --encoder msgpack --decoder msgpack
"""

from __future__ import annotations

import msgspec


def encode_msgpack(key: str, value: str) -> bytes:
    """JSON text -> MessagePack bytes (the request the service decodes as MessagePack)."""
    return msgspec.msgpack.encode(msgspec.json.decode(value.encode("utf-8")))


def decode_msgpack(key: str, value: bytes) -> str:
    """MessagePack bytes -> one line of JSON."""
    return msgspec.json.encode(msgspec.msgpack.decode(value)).decode("utf-8")
