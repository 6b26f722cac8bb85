"""A real PostgreSQL server for the reservation-store tests (``corridor.tools.pg_scratch``, which
the benches use too), or a skip naming what is missing (a failure under ``CORRIDOR_CI``)."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

from corridor.tools.pg_scratch import REQUIRE_VAR, Server, bin_dir, missing_parts, postgres_server

__all__ = ["Server", "bin_dir", "missing_parts", "postgres_server", "required_postgres_server"]


@contextlib.contextmanager
def required_postgres_server() -> Iterator[Server]:
    """``postgres_server()``, or a skip naming the missing parts (a failure under ``CORRIDOR_CI``,
    where scripts/install-test-deps must have installed them)."""
    import pytest

    missing = missing_parts()
    if missing:
        reason = f"not installed: {', '.join(missing)} (run scripts/install-test-deps)"
        if os.environ.get(REQUIRE_VAR):
            pytest.fail(f"{REQUIRE_VAR} is set and the PostgreSQL test parts are {reason}", pytrace=False)
        pytest.skip(reason)
    with postgres_server() as running:
        yield running
