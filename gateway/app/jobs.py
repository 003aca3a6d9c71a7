"""Background jobs: long work (uploads, KLV insertion, publishing) with progress and
cancellation, kept in the ``job`` table so that every service instance and ``gateway jobs``
see them.

A job kind is a callable ``run(ctx: JobContext, params: dict) -> dict`` registered with
:func:`register_kind`; it reports progress with ``ctx.progress(fraction, note)`` and stops when
``ctx.cancelled`` is set (``ctx.progress`` raises :class:`JobCancelled` then, so a kind that
reports progress needs no other check). A job may name exclusive keys (``upload:plan:3``, or
several: an upload holds its plan and its vehicle link, ``upload:vsm:HOST:PORT``): while a job
holding one of them is queued or running, another is refused on every instance (the check and
the insert run under a PostgreSQL advisory transaction lock per key, taken in sorted order, or
SQLite's write lock). The keys are stored in the job's ``exclusive_key`` column, joined by a
blank.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
import uuid
import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import select, text, update
from sqlalchemy.engine import Engine

from gateway.app import audit, events
from gateway.app.service_lists import (  # the listing, without the ORM
    job_json,
    public_error,
)
from gateway.app.service_lists import list_jobs as list_jobs
from gateway.app.service_lists import scrub_paths as scrub_paths
from gateway.errors import GatewayError, StoreError, ValidationError
from gateway.store.base import StoreSession
from gateway.store.service import ACTIVE_JOB_STATES, JobRow, JobState


class JobCancelled(Exception):
    """Raised inside a job when its cancellation was asked."""


JobFn = Callable[["JobContext", dict[str, Any]], dict[str, Any]]


@dataclass(slots=True)
class JobKind:
    name: str
    run: JobFn
    description: str = ""


KINDS: dict[str, JobKind] = {}


def register_kind(name: str, run: JobFn, description: str = "") -> None:
    KINDS[name] = JobKind(name, run, description)


@dataclass
class JobContext:
    job_id: int
    engine: Engine
    workdir: Path
    owner: str
    cancelled: threading.Event = field(default_factory=threading.Event)
    min_interval_s: float = 0.2
    event_interval_s: float = 1.0  # upload.progress events at most this often
    _last_event: float = -1e18
    _last_write: float = 0.0
    _last_cancel_poll: float = 0.0

    def progress(self, fraction: float, note: str | None = None, *, force: bool = False) -> None:
        """Record progress (throttled); raise :class:`JobCancelled` when cancelled (also when
        another instance asked, seen through the database)."""
        now = time.monotonic()
        if now - self._last_cancel_poll >= 0.5:
            self._last_cancel_poll = now
            with StoreSession(self.engine) as s:
                if s.scalar(select(JobRow.cancel_requested).where(JobRow.id == self.job_id)):
                    self.cancelled.set()
        if self.cancelled.is_set():
            raise JobCancelled()
        if force or now - self._last_write >= self.min_interval_s:
            self._last_write = now
            frac = max(0.0, min(1.0, float(fraction)))
            with StoreSession(self.engine) as s, s.begin():
                s.execute(
                    update(JobRow)
                    .where(JobRow.id == self.job_id)
                    .values(progress=frac, message=note)
                )
                if now - self._last_event >= self.event_interval_s:
                    self._last_event = now
                    row = s.get(JobRow, self.job_id)
                    if row is not None:
                        events.emit_job(s, row, note=note, progress=True)


def instance_name() -> str:
    return os.environ.get("GATEWAY_INSTANCE") or f"{socket.gethostname()}:{os.getpid()}"


log = logging.getLogger("gateway.jobs")


def _lock_key(key: str) -> int:
    return zlib.crc32(key.encode("utf-8")) - (1 << 31)


def create_job(
    engine: Engine,
    kind: str,
    params: dict[str, Any],
    *,
    owner: str,
    exclusive_key: str | Sequence[str] | None = None,
    instance: str | None = None,
) -> int:
    """Insert a queued job; refused (:class:`StoreError`) while another job holding one of the
    same exclusive keys (``exclusive_key``: one key or several) is queued or running."""
    if kind not in KINDS:
        raise ValidationError(
            f"unknown job kind {kind!r}", field="kind", expected="|".join(sorted(KINDS)), got=kind
        )
    keys = _exclusive_keys(exclusive_key)
    busy: int | None = None
    held = ""
    try:
        with StoreSession(engine) as s, s.begin():
            if keys:
                if s.bind is not None and s.bind.dialect.name == "postgresql":
                    for k in keys:  # sorted: two jobs never wait on each other's keys
                        s.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _lock_key(k)})
                else:  # take SQLite's write lock before looking
                    s.execute(update(JobRow).where(JobRow.id == -1).values(progress=0))
                active = s.execute(
                    select(JobRow.id, JobRow.exclusive_key).where(
                        JobRow.exclusive_key.is_not(None), JobRow.state.in_(ACTIVE_JOB_STATES)
                    )
                )
                for job_id, their in active:
                    common = sorted(set(keys) & set(their.split(" ")))
                    if common:
                        busy, held = job_id, " ".join(common)
                        raise _Busy()
            row = JobRow(
                kind=kind,
                state=JobState.QUEUED,
                params=params,
                exclusive_key=" ".join(keys) or None,
                progress=0.0,
                owner=owner,
                instance=instance or instance_name(),
                cancel_requested=False,
                created_at=datetime.now(UTC),
            )
            s.add(row)
            s.flush()
            events.emit_job(s, row)
            audit.append_in(
                s, owner, f"job.{kind}.started", target=f"job:{row.id}", details={"params": params}
            )
            return row.id
    except _Busy:
        # the refusal is recorded in a transaction of its own: the refused work rolled back
        audit.append(
            engine,
            owner,
            f"job.{kind}.started",
            target=held,
            outcome="refused",
            details={"running_job": busy, "exclusive_keys": keys},
        )
        raise StoreError(
            f"job {busy} ({held}) is already queued or running",
            field="exclusive_key",
            rule="one active job per exclusive key (an upload: its plan, its vehicle link)",
            got=held,
        ) from None


def _exclusive_keys(key: str | Sequence[str] | None) -> list[str]:
    """The sorted, distinct exclusive keys of a job (none for None or empty)."""
    keys = [key] if isinstance(key, str) else list(key or ())
    for k in keys:
        if not k or any(c.isspace() for c in k) or len(k) > 200:
            raise ValidationError(
                "an exclusive key is 1-200 characters without blanks",
                field="exclusive_key",
                got=k,
            )
    return sorted(set(keys))


class _Busy(Exception):
    pass


def get_job(engine: Engine, job_id: int) -> dict[str, Any]:
    with StoreSession(engine) as s:
        r = s.get(JobRow, job_id)
        if r is None:
            raise StoreError(f"no job {job_id}", field="job_id", rule="job exists", got=job_id)
        return job_json(r)


def request_cancel(engine: Engine, job_id: int, *, by: str) -> dict[str, Any]:
    """Ask a job to stop: a queued one is cancelled at once, a running one at its next
    progress report (on whichever instance runs it)."""
    with StoreSession(engine) as s, s.begin():
        r = s.get(JobRow, job_id, with_for_update=True)
        if r is None:
            raise StoreError(f"no job {job_id}", field="job_id", rule="job exists", got=job_id)
        if r.state in ACTIVE_JOB_STATES:
            r.cancel_requested = True
            if r.state == JobState.QUEUED:
                r.state = JobState.CANCELLED
                r.finished_at = datetime.now(UTC)
            audit.append_in(s, by, f"job.{r.kind}.cancel", target=f"job:{job_id}")
        return job_json(r)


def _finish(
    engine: Engine,
    job_id: int,
    state: str,
    *,
    result: dict[str, Any] | None = None,
    error: dict[str, Any] | None = None,
) -> None:
    with StoreSession(engine) as s, s.begin():
        r = s.get(JobRow, job_id)
        if r is None:
            return
        r.state = state
        r.finished_at = datetime.now(UTC)
        if state == JobState.SUCCEEDED:
            r.progress = 1.0
        r.result = result
        r.error = error = public_error(error)
        events.emit_job(s, r, error=(error or {}).get("message") if error else None)
        audit.append_in(
            s,
            r.owner,
            f"job.{r.kind}.{state}",
            target=f"job:{job_id}",
            outcome="ok" if state == JobState.SUCCEEDED else "failed",
            details={"result": result, "error": error},
        )


def run_job(engine: Engine, job_id: int, workroot: Path, ctx: JobContext | None = None) -> str:
    """Run a queued job in this thread; returns its final state."""
    with StoreSession(engine) as s, s.begin():
        r = s.get(JobRow, job_id, with_for_update=True)
        if r is None or r.state != JobState.QUEUED:
            return r.state if r is not None else "missing"
        r.state = JobState.RUNNING
        r.started_at = datetime.now(UTC)
        kind, params, owner = r.kind, dict(r.params or {}), r.owner
    workdir = workroot / str(job_id)
    workdir.mkdir(parents=True, exist_ok=True)
    ctx = ctx or JobContext(job_id=job_id, engine=engine, workdir=workdir, owner=owner)
    ctx.workdir = workdir
    try:
        result = KINDS[kind].run(ctx, params)
    except JobCancelled:
        _finish(
            engine,
            job_id,
            JobState.CANCELLED,
            error={"error": "Cancelled", "code": "cancelled", "message": "cancelled on request"},
        )
        return JobState.CANCELLED
    except GatewayError as exc:
        _finish(engine, job_id, JobState.FAILED, error=exc.to_dict())
        return JobState.FAILED
    except Exception:
        # the traceback (with the server's paths) goes to the server log only
        log.exception("job %s (%s) failed on an internal error", job_id, kind)
        _finish(
            engine,
            job_id,
            JobState.FAILED,
            error={
                "error": "InternalError",
                "code": "internal-error",
                "message": f"job {job_id} failed on an internal error (see the server log)",
            },
        )
        return JobState.FAILED
    _finish(engine, job_id, JobState.SUCCEEDED, result=result)
    return JobState.SUCCEEDED


class JobRunner:
    """Runs jobs on a small thread pool; one per service instance."""

    def __init__(self, engine: Engine, workroot: Path, *, workers: int = 2) -> None:
        self.engine = engine
        self.workroot = Path(workroot)
        self.workroot.mkdir(parents=True, exist_ok=True)
        self.instance = instance_name() + ":" + uuid.uuid4().hex[:6]
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="gw-job")
        self._contexts: dict[int, JobContext] = {}
        self._lock = threading.Lock()
        self.counts: dict[str, int] = {}

    def submit(
        self,
        kind: str,
        params: dict[str, Any],
        *,
        owner: str,
        exclusive_key: str | Sequence[str] | None = None,
    ) -> int:
        job_id = create_job(
            self.engine,
            kind,
            params,
            owner=owner,
            exclusive_key=exclusive_key,
            instance=self.instance,
        )
        ctx = JobContext(
            job_id=job_id, engine=self.engine, workdir=self.workroot / str(job_id), owner=owner
        )
        with self._lock:
            self._contexts[job_id] = ctx
        self._pool.submit(self._run, job_id, ctx)
        return job_id

    def _run(self, job_id: int, ctx: JobContext) -> None:
        try:
            state = run_job(self.engine, job_id, self.workroot, ctx)
            with self._lock:
                self.counts[state] = self.counts.get(state, 0) + 1
        finally:
            with self._lock:
                self._contexts.pop(job_id, None)

    def cancel(self, job_id: int, *, by: str) -> dict[str, Any]:
        d = request_cancel(self.engine, job_id, by=by)
        with self._lock:
            ctx = self._contexts.get(job_id)
        if ctx is not None:
            ctx.cancelled.set()
        return d

    def running(self) -> int:
        with self._lock:
            return len(self._contexts)

    def shutdown(self, *, wait: bool = True) -> None:
        with self._lock:
            for ctx in self._contexts.values():
                ctx.cancelled.set()
        self._pool.shutdown(wait=wait, cancel_futures=True)


def fail_interrupted(engine: Engine) -> int:
    """Mark as failed the queued/running jobs of instances on this host whose process is gone
    (called at service start); jobs of other hosts, and of live processes, are left alone.
    Returns how many were marked."""
    n = 0
    me = instance_name()
    with StoreSession(engine) as s, s.begin():
        for r in s.scalars(select(JobRow).where(JobRow.state.in_(ACTIVE_JOB_STATES))):
            inst = r.instance or ""
            if not inst.startswith(socket.gethostname() + ":"):
                continue
            pid = inst.split(":")[1] if ":" in inst else ""
            if pid.isdigit() and int(pid) != os.getpid() and _alive(int(pid)):
                continue
            if inst.startswith(me + ":"):
                continue  # ours, running now
            r.state = JobState.FAILED
            r.finished_at = datetime.now(UTC)
            r.error = {
                "error": "InstanceStopped",
                "code": "instance-stopped",
                "message": f"the service instance running it stopped ({inst})",
            }
            n += 1
    return n


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# --------------------------------------------------------------------------- built-in kinds


def _sleep_job(ctx: JobContext, params: dict[str, Any]) -> dict[str, Any]:
    """A diagnostic job: ``steps`` steps of ``interval_s`` seconds (tests, health checks)."""
    steps = int(params.get("steps", 10))
    interval = float(params.get("interval_s", 0.1))
    if not (0 < steps <= 10_000 and 0 <= interval <= 60):
        raise ValidationError("steps 1..10000, interval_s 0..60", field="params", got=params)
    for i in range(steps):
        ctx.progress(i / steps, f"step {i + 1}/{steps}", force=True)
        time.sleep(interval)
    return {"steps": steps}


register_kind("sleep", _sleep_job, "diagnostic: wait in steps (progress and cancellation)")
