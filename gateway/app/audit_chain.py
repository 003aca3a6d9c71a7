"""The audit trail's hash chain and its verification, on SQLAlchemy Core.

A record's hash (:func:`record_hash`) is the SHA-256 of a canonical JSON of its fields and the
hash of the record before it (:data:`GENESIS` for the first). :func:`verify` walks the chain
and reports every edited, deleted, inserted or re-ordered record, a cut tail, each anchor the
trail no longer holds and each approved plan version whose seal does not hold. These reads
import neither the ORM nor the appending side (:mod:`gateway.app.audit`, which re-exports
them): ``gateway audit verify`` and ``audit anchor`` start without them (issue 12 §6).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.engine import Engine

from gateway.store.plan_tables import PlanStatus, plan_version_table
from gateway.store.service_tables import audit_head_table, audit_table

GENESIS = "0" * 64

_PLAIN = (str, int, float, bool, type(None))


def canonical(d: Any) -> Any:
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
        "details": canonical(details),
        "prev": prev_hash,
    }
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def row_hash(r: Any) -> str:
    """The hash record ``r`` (a Core row or the ORM's ``AuditRow``) should carry."""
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
    with engine.connect() as conn:
        head = conn.execute(select(audit_head_table).where(audit_head_table.c.id == 1)).first()
        prev_hash = GENESIS
        expect = 1
        records = select(audit_table).order_by(audit_table.c.seq)
        for r in conn.execution_options(yield_per=2000).execute(records):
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
            if row_hash(r) != r.hash:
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

    v = plan_version_table.c
    out: list[dict[str, Any]] = []
    with engine.connect() as conn:
        q = select(plan_version_table).where(v.status == PlanStatus.APPROVED)
        for row in conn.execute(q.order_by(v.plan_id, v.version)):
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
    A = audit_table.c
    with engine.connect() as conn:
        head = conn.execute(select(audit_head_table).where(audit_head_table.c.id == 1)).first()
        at = None
        if head is not None:
            at = conn.scalar(select(A.at).where(A.seq == head.seq))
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
    A = audit_table.c
    with engine.connect() as conn:
        for a in anchors:
            seq, want = int(a["seq"]), str(a["hash"])
            if seq == 0:
                continue
            got = conn.scalar(select(A.hash).where(A.seq == seq))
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
