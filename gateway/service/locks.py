"""Locks shared by every service instance of one database.

PostgreSQL: a session advisory lock (``pg_advisory_lock``) on a connection of its own, held
while the body runs, so two instances never run the body for the same key at once. SQLite (one
machine): a process-local lock plus an ``fcntl`` lock on a file beside the database.
"""

from __future__ import annotations

import contextlib
import threading
import zlib
from collections.abc import Iterator
from pathlib import Path

from sqlalchemy import text
from sqlalchemy.engine import Engine

_local: dict[str, threading.Lock] = {}
_guard = threading.Lock()


def _key(name: str) -> int:
    return zlib.crc32(name.encode("utf-8")) - (1 << 31)


@contextlib.contextmanager
def named_lock(engine: Engine, name: str) -> Iterator[None]:
    with _guard:
        local = _local.setdefault(name, threading.Lock())
    with local:
        if engine.dialect.name == "postgresql":
            with engine.connect() as conn:
                conn.execute(text("SELECT pg_advisory_lock(:k)"), {"k": _key(name)})
                conn.commit()
                try:
                    yield
                finally:
                    conn.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": _key(name)})
                    conn.commit()
        else:
            db = engine.url.database
            if not db or db == ":memory:":
                yield
                return
            import fcntl

            path = Path(f"{db}.locks")
            with open(path, "a+") as fh:
                fcntl.lockf(fh, fcntl.LOCK_EX, 1, _key(name) & 0x7FFFFFFF)
                try:
                    yield
                finally:
                    fcntl.lockf(fh, fcntl.LOCK_UN, 1, _key(name) & 0x7FFFFFFF)
