"""A child process (``corridor serve`` mostly) whose output a thread reads line by line, setting
``ready`` at the service's ready line: for the tests that start the service as a real process."""

from __future__ import annotations

import subprocess
import threading
import time
from dataclasses import dataclass, field

from corridor.tools.processes import stop_process

#: What ``corridor serve`` logs once it answers.
READY_MARK = " ready in "


@dataclass
class LoggedProcess:
    """A started process, the lines it wrote so far and whether it logged the ready line."""

    proc: subprocess.Popen
    lines: list[str] = field(default_factory=list)
    ready: threading.Event = field(default_factory=threading.Event)
    reader: threading.Thread | None = None

    def output(self) -> str:
        """Everything it wrote so far."""
        return "".join(self.lines)

    def seen(self, text: str) -> bool:
        """Whether a line written so far holds ``text``."""
        return any(text in line for line in list(self.lines))

    def wait_for(self, text: str, timeout: float) -> bool:
        """Wait up to ``timeout`` seconds for a line holding ``text`` (False: none came, or the
        process ended without one)."""
        until = time.monotonic() + timeout
        while time.monotonic() < until:
            if self.seen(text):
                return True
            if self.proc.poll() is not None and (self.reader is None or not self.reader.is_alive()):
                return self.seen(text)
            time.sleep(0.05)
        return self.seen(text)

    def stop(self, grace: float | None) -> None:
        """SIGTERM and ``grace`` seconds to end, then SIGKILL (None: SIGKILL at once); then the
        reader is joined."""
        if grace is None:
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.wait(30)
        elif self.proc.poll() is None:
            stop_process(self.proc, grace)
        if self.reader is not None:
            self.reader.join(5)


def start_logged(command: list[str], env: dict[str, str]) -> LoggedProcess:
    """Start ``command`` with stdout and stderr in one pipe, read by a daemon thread."""
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    logged = LoggedProcess(proc)

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            logged.lines.append(line)
            if READY_MARK in line:
                logged.ready.set()

    logged.reader = threading.Thread(target=pump, daemon=True)
    logged.reader.start()
    return logged
