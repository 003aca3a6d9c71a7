"""The inbox folder: files dropped by a message-handling system are ingested, then moved to
``processed/`` (every message taken) or ``failed/`` (any rejected, or unreadable), with a
receipt ``NAME.receipt.json`` beside the moved file.

Order of work for one file, and why a crash at any point neither loses nor doubles a message:

1. read the file and ingest it: each message is committed on its own and is idempotent by
   SHA-256 (a second ingest of the same text reports ``duplicate`` and stores nothing);
2. write the receipt atomically (a temporary file, fsync, ``os.replace``) into the target
   folder, and record it in ``inbox_receipt``;
3. move the file (``os.replace``, atomic on one file system) into the target folder.

A crash before 3 leaves the file in the inbox: it is ingested again at the next scan, which
stores nothing twice, and its receipt is rewritten. A crash after 3 has nothing left to do.
Files being written are skipped until their size and mtime stay the same for one scan; names
starting with ``.`` and ``*.part``/``*.tmp`` are ignored.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from gateway.app import audit
from gateway.app.intake import ingest_bytes
from gateway.store.service import InboxReceiptRow

_SKIP_SUFFIXES = (".part", ".tmp", ".receipt.json")


def _crash_point(stage: str) -> None:
    """Test hook: ``GATEWAY_INBOX_CRASH=stage`` kills the process hard at that stage."""
    if os.environ.get("GATEWAY_INBOX_CRASH") == stage:
        os._exit(137)


def write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:  # pragma: no cover - some file systems refuse a directory fsync
        pass


def _target_name(folder: Path, name: str, sha: str) -> str:
    """``name``, or ``name`` with a hash prefix when a different file of that name is there."""
    p = folder / name
    if not p.exists():
        return name
    try:
        if hashlib.sha256(p.read_bytes()).hexdigest() == sha:
            return name
    except OSError:
        pass
    stem, dot, ext = name.partition(".")
    return f"{stem}.{sha[:12]}{dot}{ext}"


def process_file(
    engine: Engine, path: Path, *, strict: bool = False, metrics: Any = None
) -> dict[str, Any]:
    """Ingest one inbox file, write its receipt, move it; returns the receipt."""
    inbox = path.parent
    data = path.read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    # each message is stored with its audit record in one transaction: a crash before the
    # receipt re-ingests the file as duplicates, and the records are already there
    results = ingest_bytes(
        engine, data, source=f"inbox:{path.name}", strict=strict, audit_actor="inbox"
    )
    _crash_point("after-ingest")
    ok = all(r.taken for r in results)
    outcome = "processed" if ok else "failed"
    folder = inbox / outcome
    folder.mkdir(exist_ok=True)
    name = _target_name(folder, path.name, sha)
    receipt = {
        "file": path.name,
        "moved_to": f"{outcome}/{name}",
        "sha256": sha,
        "bytes": len(data),
        "outcome": outcome,
        "received_at": datetime.now(UTC).isoformat().replace("+00:00", "Z"),
        "messages": len(results),
        "taken": sum(1 for r in results if r.taken),
        "rejected": sum(1 for r in results if not r.taken),
        "results": [r.to_dict() for r in results],
    }
    with Session(engine) as s, s.begin():
        s.add(
            InboxReceiptRow(
                file_name=path.name,
                sha256=sha,
                size_bytes=len(data),
                outcome=outcome,
                moved_to=receipt["moved_to"],
                results=receipt["results"],
                received_at=datetime.now(UTC),
            )
        )
    write_atomic(folder / f"{name}.receipt.json", json.dumps(receipt, indent=2).encode())
    _crash_point("after-receipt")
    os.replace(path, folder / name)
    if metrics is not None:
        for r in results:
            metrics.inc("gateway_messages_total", status=r.status)
            if r.status == "rejected":
                metrics.inc("gateway_messages_rejected_total")
            elif r.status != "duplicate":
                metrics.inc("gateway_messages_ingested_total")
    return receipt


def pending(folder: Path) -> list[Path]:
    return sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and not p.name.startswith(".") and not p.name.endswith(_SKIP_SUFFIXES)
    )


class InboxWatcher:
    """Polls ``folder`` every ``poll_s`` seconds in a thread of its own."""

    def __init__(
        self,
        engine: Engine,
        folder: str | os.PathLike[str],
        *,
        poll_s: float = 1.0,
        strict: bool = False,
        metrics: Any = None,
    ) -> None:
        self.engine = engine
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.poll_s = poll_s
        self.strict = strict
        self.metrics = metrics
        self.processed = 0
        self.failed = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seen: dict[str, tuple[int, int]] = {}

    def scan_once(self, *, settle: bool = True) -> list[dict[str, Any]]:
        """Process the files that are ready; with ``settle``, a file is ready once its size
        and mtime were the same at the previous scan."""
        out = []
        now_seen: dict[str, tuple[int, int]] = {}
        for p in pending(self.folder):
            try:
                st = p.stat()
            except FileNotFoundError:
                continue
            sig = (st.st_size, st.st_mtime_ns)
            if settle and self._seen.get(p.name) != sig:
                now_seen[p.name] = sig
                continue
            try:
                rec = process_file(self.engine, p, strict=self.strict, metrics=self.metrics)
            except Exception as exc:  # the file stays; retried at the next scan
                now_seen[p.name] = sig
                audit.append(
                    self.engine,
                    "inbox",
                    "inbox.error",
                    target=f"file:{p.name}",
                    outcome="failed",
                    details={"error": f"{type(exc).__name__}: {exc}"[:500]},
                )
                continue
            if rec["outcome"] == "processed":
                self.processed += 1
            else:
                self.failed += 1
            out.append(rec)
        self._seen = now_seen
        return out

    def _loop(self) -> None:
        import fcntl

        # one watcher per inbox folder, whatever the number of processes serving
        with open(self.folder / ".watcher.lock", "a+") as lock:
            while not self._stop.is_set():
                try:
                    fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except OSError:
                    self._stop.wait(self.poll_s)
            self._watch()

    def _watch(self) -> None:
        while not self._stop.is_set():
            with contextlib.suppress(Exception):  # keep watching
                self.scan_once()
            self._stop.wait(self.poll_s)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="gw-inbox", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
