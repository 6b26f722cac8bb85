"""A scratch PostgreSQL server for the reservation-store tests and benches: ``initdb`` on a temporary directory,
``pg_ctl`` listening on 127.0.0.1 at a free port (and a socket in that directory only), stopped
and removed afterwards. Run as the current user, or as the Debian package's ``postgres`` user
when that is root (PostgreSQL refuses to run as root). ``scripts/install-test-deps`` installs
Debian's postgresql (15) and psycopg; without them the tests skip (fail under CORRIDOR_CI=1)."""

from __future__ import annotations

import contextlib
import os
import pwd
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from corridor.tools.processes import free_port

#: Where Debian puts the server's binaries (not on PATH).
BIN_DIRS = (Path("/usr/lib/postgresql/15/bin"), Path("/usr/lib/postgresql/16/bin"), Path("/usr/lib/postgresql/17/bin"))
REQUIRE_VAR = "CORRIDOR_CI"
SERVER_USER = "postgres"  # the Debian package's system user; the server runs as it under root


def bin_dir() -> Path | None:
    """The folder with initdb and pg_ctl (Debian's, or the one on PATH), None when absent."""
    for folder in BIN_DIRS:
        if (folder / "initdb").is_file() and (folder / "pg_ctl").is_file():
            return folder
    found = shutil.which("initdb")
    return Path(found).parent if found and shutil.which("pg_ctl") else None


def missing_parts() -> list[str]:
    """What of the PostgreSQL tests' outside parts is not installed here (empty: all are)."""
    missing = []
    if bin_dir() is None:
        missing.append("the PostgreSQL server (Debian package postgresql)")
    if os.geteuid() == 0:
        try:
            pwd.getpwnam(SERVER_USER)
        except KeyError:
            missing.append(f"the user {SERVER_USER!r} to run PostgreSQL as (root may not)")
    try:
        import psycopg  # noqa: F401
    except ImportError:
        missing.append("psycopg 3 (pip install 'psycopg[binary]')")
    return missing


@dataclass
class Server:
    """A running server: ``url`` for psycopg and the store, ``folder`` (data and socket)."""

    url: str
    port: int
    folder: Path
    bin: Path
    user: str | None

    def ctl(self, *args: str, timeout: float = 60.0) -> None:
        """``pg_ctl ARGS`` on this server's data directory (as the server's user)."""
        subprocess.run([str(self.bin / "pg_ctl"), "-D", str(self.folder / "data"), *args], check=True,
                       user=self.user, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, timeout=timeout)

    def start(self) -> None:
        options = f"-c listen_addresses=127.0.0.1 -p {self.port} -k {self.folder} -c fsync=off"
        self.ctl("-w", "-t", "60", "-l", str(self.folder / "server.log"), "-o", options, "start")

    def stop(self) -> None:
        self.ctl("-w", "-t", "60", "-m", "fast", "stop")


@contextlib.contextmanager
def postgres_server() -> Iterator[Server]:
    """A fresh PostgreSQL cluster (trust authentication, loopback only) with a database
    ``corridor``; yields the running ``Server`` and removes it all afterwards."""
    folder_bin = bin_dir()
    assert folder_bin is not None, "PostgreSQL is not installed: run scripts/install-test-deps"
    folder = Path(tempfile.mkdtemp(prefix="corridor-pg-"))  # under /tmp: the server's user reaches it
    user = SERVER_USER if os.geteuid() == 0 else None
    if user is not None:
        shutil.chown(folder, user, user)
    login = user or pwd.getpwuid(os.geteuid()).pw_name
    server = Server(f"postgresql://{login}@127.0.0.1:{{port}}/corridor", free_port(), folder, folder_bin, user)
    server.url = server.url.format(port=server.port)
    try:
        subprocess.run([str(folder_bin / "initdb"), "-D", str(folder / "data"), "-A", "trust", "-U", login,
                        "--no-sync", "-E", "UTF8"], check=True, user=user, cwd=folder,
                       stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, timeout=120)
        server.start()
        try:
            subprocess.run([str(folder_bin / "createdb"), "-h", "127.0.0.1", "-p", str(server.port), "-U", login,
                            "corridor"], check=True, user=user, timeout=60)
            yield server
        finally:
            with contextlib.suppress(subprocess.SubprocessError):
                server.stop()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
