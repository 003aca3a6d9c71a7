"""The audit trail: an append-only hash chain of every state change.

Each record holds who, when, what (action, target, outcome, details) and the hash of the record
before it; its own hash is the SHA-256 of a canonical JSON of all of that. ``audit_head`` keeps
the newest sequence number and hash: an append first updates that single row, which takes the
write lock on SQLite and a row lock on PostgreSQL, so concurrent appends (threads, processes,
service instances) get consecutive sequence numbers. :func:`verify` detects an edited record
(its hash), a deleted or inserted one (sequence gap, broken link) and a deleted tail (the head).
"""

from __future__ import annotations

from collections.abc import Iterable
from contextvars import ContextVar
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import bindparam, select, update
from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

# the chain and its reads, without the ORM (`gateway audit verify` imports them alone)
from gateway.app.audit_chain import GENESIS as GENESIS
from gateway.app.audit_chain import VerifyReport as VerifyReport
from gateway.app.audit_chain import anchor as anchor
from gateway.app.audit_chain import canonical, record_hash, row_hash
from gateway.app.audit_chain import check_anchors as check_anchors
from gateway.app.audit_chain import check_seals_of as check_seals_of
from gateway.app.audit_chain import verify as verify
from gateway.app.service_lists import list_records as list_records  # without the ORM
from gateway.app.service_lists import record_json as record_json
from gateway.store.base import StoreSession
from gateway.store.repository import bulk_insert
from gateway.store.service import AuditHeadRow, AuditRow

OUTCOMES = ("ok", "refused", "failed")


def append_in(
    s: Session,
    actor: str,
    action: str,
    *,
    target: str | None = None,
    outcome: str = "ok",
    details: dict[str, Any] | None = None,
) -> AuditRow:
    """Append one record inside the caller's transaction ``s`` (the head row stays locked until
    it commits)."""
    if outcome not in OUTCOMES:
        raise ValueError(f"outcome must be one of {OUTCOMES}")
    res = s.execute(
        update(AuditHeadRow).where(AuditHeadRow.id == 1).values(seq=AuditHeadRow.seq + 1)
    )
    if res.rowcount == 0:  # first record ever: create the head (a racer fails on the PK)
        try:
            with s.begin_nested():
                s.add(AuditHeadRow(id=1, seq=1, hash=GENESIS))
        except IntegrityError:
            s.execute(
                update(AuditHeadRow).where(AuditHeadRow.id == 1).values(seq=AuditHeadRow.seq + 1)
            )
    head = s.execute(
        select(AuditHeadRow).where(AuditHeadRow.id == 1).execution_options(populate_existing=True)
    ).scalar_one()
    seq = head.seq
    prev = s.scalar(select(AuditRow.hash).where(AuditRow.seq == seq - 1)) if seq > 1 else GENESIS
    now = datetime.now(UTC)
    details = canonical(details)
    row = AuditRow(
        seq=seq,
        at=now,
        actor=actor,
        action=action,
        target=target,
        outcome=outcome,
        details=details,
        prev_hash=prev or GENESIS,
    )
    row.hash = row_hash(row)
    s.add(row)
    head.hash = row.hash
    s.flush()
    return row


#: Set by the service around one request: the sequence numbers of the refusals recorded (and
#: committed) while it ran, so a request refused and audited by its handler is not recorded
#: twice by the service's catch-all (gateway/service/app.py).
REFUSALS: ContextVar[list[int] | None] = ContextVar("gateway_audit_refusals", default=None)


def append(
    engine: Engine,
    actor: str,
    action: str,
    *,
    target: str | None = None,
    outcome: str = "ok",
    details: dict[str, Any] | None = None,
) -> int:
    """Append one record in a transaction of its own; returns its sequence number."""
    with StoreSession(engine) as s, s.begin():
        seq = append_in(s, actor, action, target=target, outcome=outcome, details=details).seq
    if outcome == "refused":
        seen = REFUSALS.get()
        if seen is not None:
            seen.append(seq)
    return seq


def append_many_in(s: Session, records: Iterable[dict[str, Any]]) -> list[int]:
    """Append several records (dicts of :func:`append`'s arguments) inside the caller's
    transaction ``s``; returns their sequence numbers.

    One update of the head reserves the whole run of sequence numbers and returns the hash to
    chain from (the head row is locked, on PostgreSQL, from here to the caller's commit: call
    it last), the hashes are chained in memory and the rows go in with one bulk insert. The chain is the same as
    :func:`append_in` called once per record would make."""
    recs = list(records)
    if not recs:
        return []
    for r in recs:
        if r.get("outcome", "ok") not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}")
    n = len(recs)
    # one UPDATE reserves seq+1 .. seq+n and reads the hash the chain continues from
    got = s.execute(_RESERVE, {"n": n}).first()
    if got is None:  # first records ever: append_in creates the head
        first = append_in(s, **recs[0])
        if n == 1:
            return [first.seq]
        return [first.seq, *append_many_in(s, recs[1:])]
    last_seq, prev = got
    seq0 = last_seq - n + 1
    now = datetime.now(UTC)
    rows: list[dict[str, Any]] = []
    for k, r in enumerate(recs):
        details = canonical(r.get("details"))
        body = {
            "seq": seq0 + k,
            "at": now,
            "actor": r["actor"],
            "action": r["action"],
            "target": r.get("target"),
            "outcome": r.get("outcome", "ok"),
            "details": details,
            "prev_hash": prev,
        }
        prev = record_hash(
            seq=body["seq"],
            at=now,
            actor=body["actor"],
            action=body["action"],
            target=body["target"],
            outcome=body["outcome"],
            details=details,
            prev_hash=body["prev_hash"],
        )
        body["hash"] = prev
        rows.append(body)
    bulk_insert(s, AuditRow, rows)
    s.execute(_SET_HASH, {"h": prev})
    return [r["seq"] for r in rows]


# built once: building an UPDATE costs more than running it
_RESERVE = (
    update(AuditHeadRow)
    .where(AuditHeadRow.id == 1)
    .values(seq=AuditHeadRow.seq + bindparam("n"))
    .returning(AuditHeadRow.seq, AuditHeadRow.hash)
    .execution_options(synchronize_session=False)
)
_SET_HASH = (
    update(AuditHeadRow)
    .where(AuditHeadRow.id == 1)
    .values(hash=bindparam("h"))
    .execution_options(synchronize_session=False)
)


def append_many(engine: Engine, records: Iterable[dict[str, Any]]) -> int:
    """Append several records (dicts of :func:`append`'s arguments) in one transaction."""
    with StoreSession(engine) as s, s.begin():
        return len(append_many_in(s, records))
