"""Log output of ``corridor serve``: text lines with the seconds since the process started, or one
JSON object per line (``--log-format json``) for log collectors."""

from __future__ import annotations

import json
import logging
import sys
import time

#: When this module was first imported: ``corridor`` imports it first thing, so log lines count
#: their seconds from (about) the process start.
STARTED = time.time()


class TextFormatter(logging.Formatter):
    """``<time> <LEVEL> [+<s> s] <logger>: <message>``; the elapsed seconds say where start-up went."""

    def __init__(self) -> None:
        super().__init__("%(asctime)s %(levelname)s [+%(elapsed).1f s] %(name)s: %(message)s")

    def format(self, record: logging.LogRecord) -> str:
        record.elapsed = record.created - STARTED
        return super().format(record)


class JsonFormatter(logging.Formatter):
    """One JSON object per record: time (ISO 8601, UTC), level, logger, message, elapsed_s since the
    process started, and the exception text when there is one."""

    converter = time.gmtime

    def format(self, record: logging.LogRecord) -> str:
        entry = {
            "time": self.formatTime(record, "%Y-%m-%dT%H:%M:%S") + f".{int(record.msecs):03d}Z",
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
            "elapsed_s": round(record.created - STARTED, 3),
        }
        if record.exc_info:
            entry["exception"] = self.formatException(record.exc_info)
        return json.dumps(entry, ensure_ascii=False)


def setup_logging(level: str, fmt: str = "text") -> None:
    """Send the ``corridor`` loggers to stdout at ``level`` in format ``fmt`` ("text" or "json")."""
    handler = logging.StreamHandler(sys.stdout)
    handler.setFormatter(JsonFormatter() if fmt == "json" else TextFormatter())
    root = logging.getLogger("corridor")
    root.handlers[:] = [handler]
    root.setLevel(level.upper())
    root.propagate = False
