"""The audit trail: an append-only hash chain of every state change.

Each record holds who, when, what (action, target, outcome, details) and the hash of the record
before it; its own hash is the SHA-256 of a canonical JSON of all of that. ``audit_head`` keeps
the newest sequence number and hash: an append first updates that single row, which takes the
write lock on SQLite and a row lock on PostgreSQL, so concurrent appends (threads, processes,
service instances) get consecutive sequence numbers. :func:`verify` detects an edited record
(its hash), a deleted or inserted one (sequence gap, broken link) and a deleted tail (the head).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from contextvars import ContextVar
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import bindparam, select, update
from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from gateway.app.service_lists import list_records as list_records  # without the ORM
from gateway.app.service_lists import record_json as record_json
from gateway.store.base import StoreSession
from gateway.store.plans import PlanStatus
from gateway.store.repository import bulk_insert
from gateway.store.service import AuditHeadRow, AuditRow

GENESIS = "0" * 64
OUTCOMES = ("ok", "refused", "failed")


_PLAIN = (str, int, float, bool, type(None))


def _canonical(d: Any) -> Any:
    """``d`` as its JSON round trip gives it back (what the database returns): a flat dict of
    plain values is that already."""
    if d is None:
        return None
    if type(d) is dict and all(type(k) is str and type(v) in _PLAIN for k, v in d.items()):
        return dict(d)
    return json.loads(json.dumps(d, sort_keys=True, default=str))


def record_hash(
    *,
    seq: int,
    at: datetime,
    actor: str,
    action: str,
    target: str | None,
    outcome: str,
    details: dict[str, Any] | None,
    prev_hash: str,
) -> str:
    at_utc = at.replace(tzinfo=UTC) if at.tzinfo is None else at.astimezone(UTC)
    body = {
        "seq": seq,
        "at": at_utc.strftime("%Y-%m-%dT%H:%M:%S.%fZ"),
        "actor": actor,
        "action": action,
        "target": target,
        "outcome": outcome,
        "details": _canonical(details),
        "prev": prev_hash,
    }
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _row_hash(r: AuditRow) -> str:
    return record_hash(
        seq=r.seq,
        at=r.at,
        actor=r.actor,
        action=r.action,
        target=r.target,
        outcome=r.outcome,
        details=r.details,
        prev_hash=r.prev_hash,
    )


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
    details = _canonical(details)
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
    row.hash = _row_hash(row)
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
        details = _canonical(r.get("details"))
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


@dataclass(slots=True)
class VerifyReport:
    records: int = 0
    head_seq: int | None = None
    problems: list[dict[str, Any]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "records": self.records,
            "head_seq": self.head_seq,
            "problems": self.problems,
        }


def verify(
    engine: Engine,
    anchors: Iterable[dict[str, Any]] = (),
    *,
    key: bytes | None = None,
    check_seals: bool = True,
) -> VerifyReport:
    """Walk the chain; every edited, deleted, inserted or re-ordered record is a problem, and
    so is every anchor (see :func:`anchor`) the trail no longer holds. With ``check_seals``
    every plan version marked approved must also carry a valid approval seal under ``key``
    (:mod:`gateway.app.seal`; None: the default key file, and when there is none every
    approved version is a problem): a problem ``seal`` names the plan and the version."""
    rep = VerifyReport()
    rep.problems.extend(check_anchors(engine, anchors))
    if check_seals:
        if key is None:
            from gateway.app.seal import key_path, load_key

            if key_path().is_file():
                key = load_key(create=False)
        rep.problems.extend(check_seals_of(engine, key))
    with StoreSession(engine) as s:
        head = s.get(AuditHeadRow, 1)
        prev_hash = GENESIS
        expect = 1
        for r in s.scalars(select(AuditRow).order_by(AuditRow.seq)).yield_per(2000):
            rep.records += 1
            if r.seq != expect:
                rep.problems.append(
                    {
                        "seq": r.seq,
                        "problem": "gap",
                        "message": f"records {expect}..{r.seq - 1} are missing (deleted?)",
                    }
                )
            elif r.prev_hash != prev_hash:
                rep.problems.append(
                    {
                        "seq": r.seq,
                        "problem": "link",
                        "message": "does not hold the hash of the record before it",
                    }
                )
            if _row_hash(r) != r.hash:
                rep.problems.append(
                    {
                        "seq": r.seq,
                        "problem": "edited",
                        "message": "its fields do not match its hash (edited?)",
                    }
                )
            prev_hash = r.hash
            expect = r.seq + 1
        rep.head_seq = head.seq if head is not None else None
        if head is None:
            if rep.records:
                rep.problems.append({"seq": None, "problem": "head", "message": "head missing"})
        elif head.seq != expect - 1 or head.hash != prev_hash:
            rep.problems.append(
                {
                    "seq": head.seq,
                    "problem": "tail",
                    "message": f"the head names record {head.seq} but the chain ends at "
                    f"{expect - 1} (records deleted from the end, or the head edited)",
                }
            )
    return rep


def check_seals_of(engine: Engine, key: bytes | None) -> list[dict[str, Any]]:
    """A ``seal`` problem for each plan version marked approved whose content, hash or seal
    does not hold (see :func:`gateway.app.seal.seal_problem`)."""
    from gateway.app.seal import seal_problem
    from gateway.store.plans import PlanVersionRow

    out: list[dict[str, Any]] = []
    with StoreSession(engine) as s:
        q = select(PlanVersionRow).where(PlanVersionRow.status == PlanStatus.APPROVED)
        for row in s.scalars(q.order_by(PlanVersionRow.plan_id, PlanVersionRow.version)):
            why = (
                seal_problem(key, row)
                if key is not None
                else "cannot be checked: no approval key (setting approval_key_file)"
            )
            if why is not None:
                out.append(
                    {
                        "seq": None,
                        "problem": "seal",
                        "plan_id": row.plan_id,
                        "version": row.version,
                        "message": f"plan {row.plan_id} version {row.version} {why}",
                    }
                )
    return out


# --------------------------------------------------------------------------- anchors
#
# The chain alone shows an edit, a deletion or a cut tail, but someone with write access to
# the database could rewrite every record from the edit on and the head with them. An anchor
# is the head (sequence number and hash) copied out of the database, to a place the database's
# writers cannot change (a file on another machine, a ticket, a signed e-mail). Verifying
# against the anchors then also shows a rewritten chain: record ``seq`` must still hold the
# anchored hash.


def anchor(engine: Engine) -> dict[str, Any]:
    """The current head as an anchor: ``{"seq", "hash", "at", "anchored_at"}`` (seq 0 and the
    genesis hash for an empty trail)."""
    with StoreSession(engine) as s:
        head = s.get(AuditHeadRow, 1)
        at = None
        if head is not None:
            at = s.scalar(select(AuditRow.at).where(AuditRow.seq == head.seq))
    return {
        "seq": head.seq if head is not None else 0,
        "hash": head.hash if head is not None else GENESIS,
        "at": at,
        "anchored_at": datetime.now(UTC),
    }


def check_anchors(engine: Engine, anchors: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Problems (as :func:`verify` reports them) for each anchor the trail no longer holds:
    record ``seq`` missing, or holding another hash (the chain was rewritten since)."""
    problems: list[dict[str, Any]] = []
    with StoreSession(engine) as s:
        for a in anchors:
            seq, want = int(a["seq"]), str(a["hash"])
            if seq == 0:
                continue
            got = s.scalar(select(AuditRow.hash).where(AuditRow.seq == seq))
            if got is None:
                problems.append(
                    {
                        "seq": seq,
                        "problem": "anchor",
                        "message": f"anchored record {seq} is gone (the trail was cut or rebuilt)",
                    }
                )
            elif got != want:
                problems.append(
                    {
                        "seq": seq,
                        "problem": "anchor",
                        "message": f"record {seq} no longer holds the anchored hash {want[:12]}... "
                        "(the chain was rewritten)",
                    }
                )
    return problems
