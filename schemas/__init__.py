"""corridor.schemas: the contract. Wire messages (msgspec) and file models (pydantic).

Imports neither ``corridor.core`` nor ``zenoh``.
"""
