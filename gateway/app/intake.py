"""Tasking intake: ADatP-3 text in, mission database rows out, each message all or nothing.

This is the one ingest pipeline of the gateway, used by ``gateway ingest``, the HTTP service
and the inbox alike. For each message of an input text:

1. cut the text into messages (:func:`gateway.adatp3.parser.split_messages`);
2. a message whose SHA-256 is already stored is a no-op reported as ``duplicate`` (one
   look-up for a batch of messages);
3. parse it, validate it (``strict``) and decode it to the domain model, outside any lock;
4. store it with everything decoded from it, apply its MSGID qualifier (CHG / UPD / AMP
   supersede the earlier version, MSGCORRCANX corrects or cancels what its REF names), link
   its REF sets, and (``audit_actor``) append its audit record; up to
   :data:`BATCH_MESSAGES` messages share one write transaction (held under ``write_lock``);
5. any failure in 3 leaves a rejection record holding the raw text and the errors instead, so
   nothing received is dropped; any failure in 4 rolls the batch back, and the batch is then
   written again one message per transaction, the failing message becoming a rejection.

A result is returned (acknowledged, in the service) only after its message is committed.

Concurrent ingest (several processes into one PostgreSQL database) stores each message once:
the unique constraint on ``message.sha256`` makes the loser's INSERT fail, and that failure is
reported as ``duplicate``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypedDict, Unpack

from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError, SQLAlchemyError
from sqlalchemy.orm import Session

from gateway.app import events
from gateway.app.outcomes import IngestStatus
from gateway.errors import GatewayError, LimitError, ParseError, StoreError
from gateway.errors import format_error as format_error  # where it was first defined
from gateway.model import AirspaceControlOrder, MessageHeader, Qualifier
from gateway.store import repository as repo
from gateway.store.base import StoreSession
from gateway.store.messages import MessageRow, MessageStatus

#: Default size limit of one input (a file, an upload) and of one message, in bytes.
#: ``GATEWAY_MAX_MESSAGE_BYTES`` overrides it; ``--max-bytes`` on the command line too.
DEFAULT_MAX_BYTES = 64 * 1024 * 1024
#: How much of an over-limit input the rejection record keeps.
REJECTED_HEAD_BYTES = 64 * 1024

STATUSES: tuple[IngestStatus, ...] = tuple(IngestStatus)

#: A decoder turns message text into ``(decoded model object, warnings)``; raises
#: :class:`GatewayError` on bad input. The default is :func:`adatp3_decoder`.
Decoder = Callable[[str, str | None, bool, int], tuple[Any, list[dict[str, Any]]]]


def max_bytes_default() -> int:
    env = os.environ.get("GATEWAY_MAX_MESSAGE_BYTES")
    if env:
        try:
            return int(env)
        except ValueError:
            raise LimitError(
                f"GATEWAY_MAX_MESSAGE_BYTES is not a number: {env!r}", rule="size limit"
            ) from None
    return DEFAULT_MAX_BYTES


@dataclass(slots=True, kw_only=True)
class IngestResult:
    """What happened to one message."""

    status: str
    source: str | None = None
    line: int | None = None  # 1-based first line of the message in its source
    identifier: str | None = None
    originator: str | None = None
    serial: str | None = None
    qualifier: str | None = None
    message_id: int | None = None  # database id (of the earlier copy for a duplicate)
    rejection_id: int | None = None
    affected_message_id: int | None = None  # the version superseded / message cancelled
    sha256: str | None = None
    missions: int = 0
    airspaces: int = 0
    errors: list[dict[str, Any]] = field(default_factory=list)
    warnings: list[dict[str, Any]] = field(default_factory=list)

    @property
    def taken(self) -> bool:
        """True unless the message was rejected."""
        return self.status != IngestStatus.REJECTED

    def to_dict(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "source": self.source,
            "line": self.line,
            "identifier": self.identifier,
            "originator": self.originator,
            "serial": self.serial,
            "qualifier": self.qualifier,
            "message_id": self.message_id,
            "rejection_id": self.rejection_id,
            "affected_message_id": self.affected_message_id,
            "sha256": self.sha256,
            "missions": self.missions,
            "airspaces": self.airspaces,
            "errors": self.errors,
            "warnings": self.warnings,
        }


# --------------------------------------------------------------------------- decoding


def adatp3_decoder(
    text: str, source: str | None, strict: bool, max_bytes: int
) -> tuple[Any, list[dict[str, Any]]]:
    """The ADatP-3 engine: parse, validate against the catalogue and decode one message.

    Lenient mode records every departure (grammar, catalogue, field formats) as a warning;
    strict mode raises the first as the project's own error. The intake opts into
    :func:`gateway.adatp3.bulk.bulk_ingest` (the cyclic collector paused while it reads)."""
    from gateway.adatp3.bulk import bulk_ingest
    from gateway.adatp3.decode import decode
    from gateway.adatp3.parser import parse

    with bulk_ingest():
        msg = parse(text, source=source, strict=strict, max_bytes=max_bytes)
        try:
            from gateway.adatp3.validate import validate
        except ImportError:  # pragma: no cover - catalogue validation not available
            validate = None  # type: ignore[assignment]
        if validate is not None:
            validate(msg, strict=strict)
        decoded = decode(msg, strict=strict)
    return decoded, [w.to_dict() for w in msg.warnings]


def _header_of(text: str, source: str | None) -> MessageHeader | None:
    """Best-effort MSGID of a message that could not be decoded (for the rejection record)."""
    try:
        from gateway.adatp3.decode import decode_header
        from gateway.adatp3.parser import parse

        return decode_header(parse(text, source=source))
    except GatewayError:  # no readable MSGID either
        return None


def _split(text: str, source: str | None) -> list[tuple[int, str]]:
    from gateway.adatp3.parser import split_messages

    return split_messages(text, source=source)


# --------------------------------------------------------------------------- ingest


def _shift(d: dict[str, Any], start_line: int) -> dict[str, Any]:
    """Make a message-relative line number file-relative."""
    if start_line > 1 and isinstance(d.get("line"), int):
        d = dict(d)
        d["line"] = d["line"] + start_line - 1
    return d


def _error_dicts(exc: BaseException, source: str | None, start_line: int) -> list[dict[str, Any]]:
    """The error as objects: a :class:`GatewayError` with its location (made file-relative),
    followed by the further problems a strict validation found; anything else as an
    ``InternalError`` (a fault of the gateway, still kept with the message)."""
    if isinstance(exc, GatewayError):
        d = exc.to_dict()
        if source and "source" not in d:
            d["source"] = source
        out = [_shift(d, start_line)]
        for p in list(getattr(exc, "problems", None) or [])[1:]:
            if hasattr(p, "to_dict"):
                extra = {"error": type(exc).__name__, **p.to_dict()}
                if source:
                    extra.setdefault("source", source)
                out.append(_shift(extra, start_line))
        return out
    return [
        {
            "error": "InternalError",
            "message": f"{type(exc).__name__}: {exc}",
            "source": source,
            "rule": "the gateway failed on this message; it is kept as a rejection",
        }
    ]


def _reject_in(
    s: Session,
    text: str,
    errors: list[dict[str, Any]],
    *,
    source: str | None,
    start_line: int,
    sha: str,
    header: MessageHeader | None,
    truncated: bool = False,
    size_bytes: int | None = None,
) -> IngestResult:
    """Keep a message that was not taken, inside the caller's transaction ``s``."""
    text = _UNSTORABLE.sub("\ufffd", text)  # what no database can hold as text
    rej = repo.record_rejection(
        s,
        raw_text=text,
        errors=errors,
        source=source,
        start_line=start_line,
        sha256=sha,
        size_bytes=size_bytes,
        truncated=truncated,
        header=header,
    )
    result = IngestResult(
        status=IngestStatus.REJECTED,
        source=source,
        line=start_line,
        identifier=header.identifier if header else None,
        originator=header.originator if header else None,
        serial=header.serial if header else None,
        qualifier=header.qualifier.value if header and header.qualifier else None,
        rejection_id=rej.id,
        sha256=sha,
        errors=errors,
    )
    events.emit_message(s, result, header)  # the outbox event, in this transaction
    return result


def _reject(
    engine: Engine,
    text: str,
    errors: list[dict[str, Any]],
    *,
    source: str | None,
    start_line: int,
    sha: str,
    header: MessageHeader | None,
    truncated: bool = False,
    size_bytes: int | None = None,
    audit_actor: str | None = None,
) -> IngestResult:
    """Keep a message that was not taken, in a transaction of its own (with its audit record
    when ``audit_actor`` is given)."""
    try:
        with StoreSession(engine) as s, s.begin():
            result = _reject_in(
                s,
                text,
                errors,
                source=source,
                start_line=start_line,
                sha=sha,
                header=header,
                truncated=truncated,
                size_bytes=size_bytes,
            )
            if audit_actor is not None:
                _audit_in(s, [result], audit_actor, source)
    except SQLAlchemyError as exc:
        raise StoreError(
            f"could not keep the rejected message: {exc}",
            source=source,
            line=start_line,
            rule="every received message is stored or kept as a rejection",
        ) from exc
    return result


def audit_records(
    results: Iterable[IngestResult], actor: str, source: str | None
) -> list[dict[str, Any]]:
    """The audit records of ingest results: one per message stored or rejected (a duplicate
    changes nothing and is not audited)."""
    recs = []
    for r in results:
        if r.status == IngestStatus.DUPLICATE:
            continue
        recs.append(
            {
                "actor": actor,
                "action": "message.rejected"
                if r.status == IngestStatus.REJECTED
                else "message.stored",
                "target": f"message:{r.message_id}"
                if r.message_id
                else f"rejection:{r.rejection_id}",
                "outcome": "refused" if r.status == IngestStatus.REJECTED else "ok",
                "details": {
                    "status": r.status,
                    "source": source,
                    "identifier": r.identifier,
                    "originator": r.originator,
                    "sha256": r.sha256,
                    "errors": len(r.errors),
                },
            }
        )
    return recs


def _audit_in(s: Session, results: Iterable[IngestResult], actor: str, source: str | None) -> None:
    from gateway.app import audit

    recs = audit_records(results, actor, source)
    if recs:
        audit.append_many_in(s, recs)


#: Characters neither database can hold in text: NUL (PostgreSQL) and unpaired surrogates.
_UNSTORABLE = re.compile("[\x00\ud800-\udfff]")


def _unstorable(text: str) -> int | None:
    """Offset of the first character the databases cannot store, or None."""
    m = _UNSTORABLE.search(text)
    return m.start() if m else None


def _qualifier(text: str | None) -> Qualifier | None:
    try:
        return Qualifier(text) if text else None
    except ValueError:
        return None


def _duplicate(row_id: int, header: MessageHeader | None, **kw: Any) -> IngestResult:
    return IngestResult(
        status=IngestStatus.DUPLICATE,
        message_id=row_id,
        identifier=header.identifier if header else None,
        originator=header.originator if header else None,
        serial=header.serial if header else None,
        qualifier=header.qualifier.value if header and header.qualifier else None,
        **kw,
    )


def _apply_airspace_changes(s: Session, decoded: Any, warnings: list[dict[str, Any]]) -> Any:
    """An amending ACO with ACMSTAT words is applied ACM by ACM to the version in force, so
    the stored new version holds the whole resulting airspace picture."""
    header: MessageHeader = decoded.header
    q = header.qualifier.value if header.qualifier else None
    if not isinstance(decoded, AirspaceControlOrder) or q not in repo.AMENDING_QUALIFIERS:
        return decoded
    if not any(a.status for a in decoded.airspaces):
        return decoded  # a full re-issue: it replaces the earlier version as a whole
    key = (header.identifier, header.originator, header.serial)
    previous = repo.current_versions(s, *key, -1) or repo.current_versions(s, *key, -1)
    if not previous:  # (asked twice: see repository.supersede_previous)
        return decoded
    merged, notes = repo.merge_airspace_changes(s, previous[-1].id, decoded.airspaces)
    warnings.extend(notes)
    return dataclasses.replace(decoded, airspaces=merged)


def _apply_qualifier(s: Session, row: MessageRow, decoded: Any) -> tuple[str, int | None]:
    """CHG / UPD / AMP and MSGCORRCANX semantics; returns (ingest status, affected id)."""
    header: MessageHeader = decoded.header
    if row.identifier == "MSGCORRCANX":
        return _apply_corrcanx(s, row, header, decoded)
    if row.qualifier in repo.AMENDING_QUALIFIERS:
        prev = repo.supersede_previous(s, row)
        if prev is None:
            row.warnings = [
                *row.warnings,
                {
                    "message": f"{row.qualifier} message: no earlier {row.identifier} from "
                    f"{row.originator} serial {row.serial or '-'} to amend; stored as new",
                    "rule": "MSGID qualifier",
                },
            ]
            return IngestStatus.STORED, None
        if row.status == MessageStatus.SUPERSEDED:
            return IngestStatus.STORED, prev.id
        return IngestStatus.AMENDED, prev.id
    same = repo.current_version_ids(s, row.identifier, row.originator, row.serial, row.id)
    if same:
        row.warnings = [
            *row.warnings,
            {
                "message": f"message #{same[-1]} in force has the same identifier, originator "
                f"and serial ({row.identifier} {row.originator} {row.serial or '-'}); both are "
                "kept and the newer one wins in mission look-ups",
                "rule": "MSGID identity",
            },
        ]
    return IngestStatus.STORED, None


def _apply_corrcanx(
    s: Session, row: MessageRow, header: MessageHeader, decoded: Any
) -> tuple[str, int | None]:
    """MSGCORRCANX (seed L18498-L18500) cancels or corrects the message its REF names; a
    MSGCANX set or the CAN qualifier means cancel, otherwise it is a correction."""
    set_ids = {r.set_id for r in getattr(decoded, "raw_sets", None) or []}
    cancel = "MSGCANX" in set_ids or row.qualifier == "CAN"
    target: MessageRow | None = None
    for ref in header.references:
        if ref.message_type and ref.message_type.upper() != "MSGCORRCANX":
            target = repo.find_referenced(s, ref)
            if target is not None:
                break
    if target is None:
        row.warnings = [
            *row.warnings,
            {
                "message": "MSGCORRCANX: the referenced message is not in the database",
                "rule": "MSGCORRCANX REF",
            },
        ]
        return IngestStatus.STORED, None
    if cancel:
        repo.cancel_message(s, target, row)
        return IngestStatus.CANCELLED, target.id
    repo.correct_message(s, target, row)
    return IngestStatus.AMENDED, target.id


@dataclass(slots=True)
class _Prepared:
    """One message after the work that needs no database: hash, character check, decode."""

    text: str
    start_line: int
    sha: str
    decoded: Any = None
    warnings: list[dict[str, Any]] = field(default_factory=list)
    errors: list[dict[str, Any]] | None = None  # not taken: kept as a rejection
    header: MessageHeader | None = None
    duplicate: IngestResult | None = None  # already stored (found before decoding)


def _stored_by_sha(engine_or_session: Any, shas: list[str]) -> dict[str, IngestResult]:
    """Duplicates among ``shas``: one indexed query."""
    if not shas:
        return {}
    if isinstance(engine_or_session, Session):
        return _dups(repo.stored_headers_by_sha256(engine_or_session, shas))
    with StoreSession(engine_or_session) as s:
        return _dups(repo.stored_headers_by_sha256(s, shas))


def _dups(found: dict[str, tuple[Any, ...]]) -> dict[str, IngestResult]:
    return {
        sha: _duplicate(
            mid,
            MessageHeader(
                identifier=ident,
                originator=orig,
                serial=serial,
                qualifier=_qualifier(qual),
            ),
            sha256=sha,
        )
        for sha, (mid, ident, orig, serial, qual) in found.items()
    }


def _as_duplicate(d: IngestResult, source: str | None, start_line: int) -> IngestResult:
    return dataclasses.replace(d, source=source, line=start_line, warnings=[], errors=[])


def _prepare(
    text: str,
    start_line: int,
    *,
    source: str | None,
    strict: bool,
    limit: int,
    decoder: Decoder,
    known: dict[str, IngestResult],
    sha: str | None = None,
) -> _Prepared:
    sha = sha or repo.sha256_text(text)
    p = _Prepared(text=text, start_line=start_line, sha=sha)
    bad = _unstorable(text)
    if bad is not None:
        err = ParseError(
            "the message holds a NUL or an unpaired surrogate character, which no ADatP-3 "
            "field may hold (kept with U+FFFD in its place)",
            source=source,
            offset=bad,
            rule="ADATP3-CHARSET",
            got=f"U+{ord(text[bad]):04X}",
        )
        p.errors = [err.to_dict()]
        return p
    dup = known.get(sha)
    if dup is not None:
        p.duplicate = _as_duplicate(dup, source, start_line)
        return p
    try:
        decoded, warnings = decoder(text, source, strict, limit)
    except GatewayError as exc:  # the input's fault (a bug in the decoder raises)
        p.errors = _error_dicts(exc, source, start_line)
        p.header = _header_of(text, source)
        return p
    p.decoded = decoded
    p.header = decoded.header
    p.warnings = [_shift(w, start_line) for w in warnings]
    return p


def _store_in(s: Session, p: _Prepared, source: str | None) -> IngestResult:
    """Store one decoded message inside ``s`` (raises on any failure: the caller rolls back)."""
    warnings = list(p.warnings)
    decoded = _apply_airspace_changes(s, p.decoded, warnings)
    row = repo.save_message(
        s,
        decoded,
        raw_text=p.text,
        sha256=p.sha,
        source=source,
        start_line=p.start_line,
        warnings=warnings,
    )
    status, affected = _apply_qualifier(s, row, decoded)
    repo.resolve_references(s, row)
    result = IngestResult(
        status=status,
        source=source,
        line=p.start_line,
        identifier=row.identifier,
        originator=row.originator,
        serial=row.serial,
        qualifier=row.qualifier,
        message_id=row.id,
        affected_message_id=affected,
        sha256=p.sha,
        missions=len(getattr(decoded, "missions", None) or []),
        airspaces=len(getattr(decoded, "airspaces", None) or []),
        warnings=list(row.warnings),
    )
    events.emit_message(s, result, decoded.header, p.decoded)  # the outbox events, here
    return result


def _commit_batch(
    engine: Engine,
    batch: list[_Prepared],
    source: str | None,
    audit_actor: str | None,
) -> list[IngestResult]:
    """Store (or keep as rejections) every message of ``batch`` in one transaction, with their
    audit records. Any failure rolls the whole batch back; the caller then commits message by
    message, so one bad message never costs another its place."""
    with StoreSession(engine) as s, s.begin():
        repo.defer_child_rows(s)  # one bulk insert per child table for the whole batch
        fresh = [p.sha for p in batch if p.duplicate is None and p.errors is None]
        # stored by another writer since the first look (PostgreSQL: concurrent instances)
        late = _stored_by_sha(s, fresh)
        results: list[IngestResult] = []
        here: dict[str, IngestResult] = {}
        for p in batch:
            if p.duplicate is not None:
                r = p.duplicate
            elif p.errors is not None:
                r = _reject_in(
                    s,
                    p.text,
                    p.errors,
                    source=source,
                    start_line=p.start_line,
                    sha=p.sha,
                    header=p.header,
                )
            elif p.sha in late:
                r = _as_duplicate(late[p.sha], source, p.start_line)
            elif p.sha in here:  # the same text twice in one input
                r = _as_duplicate(here[p.sha], source, p.start_line)
            else:
                r = _store_in(s, p, source)
                here[p.sha] = r
            results.append(r)
        repo.flush_pending(s)  # (a failure here rolls the batch back like any other)
        if audit_actor is not None:
            _audit_in(s, results, audit_actor, source)  # last: the head row is locked from here
    return results


def _commit_one(
    engine: Engine, p: _Prepared, source: str | None, audit_actor: str | None
) -> IngestResult:
    """One message in a transaction of its own (see the module docstring, steps 4-5)."""
    if p.duplicate is not None:
        return p.duplicate
    if p.errors is not None:
        return _reject(
            engine,
            p.text,
            p.errors,
            source=source,
            start_line=p.start_line,
            sha=p.sha,
            header=p.header,
            audit_actor=audit_actor,
        )
    try:
        with StoreSession(engine) as s, s.begin():
            dup = _stored_by_sha(s, [p.sha]).get(p.sha)
            if dup is not None:
                return _as_duplicate(dup, source, p.start_line)
            result = _store_in(s, p, source)
            if audit_actor is not None:
                _audit_in(s, [result], audit_actor, source)
        return result
    except IntegrityError as exc:
        dup = _stored_by_sha(engine, [p.sha]).get(p.sha)
        if dup is not None:  # another process stored the same text first
            return _as_duplicate(dup, source, p.start_line)
        refused = StoreError(f"the database refused the message: {exc.orig}", rule="integrity")
        errors = _error_dicts(refused, source, p.start_line)
    except (GatewayError, SQLAlchemyError) as exc:  # the message, or the database, refused
        errors = _error_dicts(exc, source, p.start_line)
    return _reject(
        engine,
        p.text,
        errors,
        source=source,
        start_line=p.start_line,
        sha=p.sha,
        header=p.header,
        audit_actor=audit_actor,
    )


#: Messages and bytes of text per write transaction: enough to spread the commit (and, on
#: SQLite, the writer lock) over many messages, small enough that a long file shows progress
#: and that a failed batch costs little to redo message by message.
BATCH_MESSAGES = 64
BATCH_BYTES = 4 * 1024 * 1024

WriteLock = Callable[[], contextlib.AbstractContextManager[Any]]


def _ingest_parts(
    engine: Engine,
    parts: list[tuple[int, str]],
    *,
    source: str | None,
    strict: bool,
    limit: int,
    decoder: Decoder,
    audit_actor: str | None,
    write_lock: WriteLock | None,
) -> Iterator[IngestResult]:
    """Steps 2-5 of the module docstring for each message, in batches: hashes and duplicates
    (one query) and decoding outside any lock, then one write transaction per batch under
    ``write_lock`` (SQLite's single writer), falling back to one transaction per message
    when a batch fails."""
    lock = write_lock or contextlib.nullcontext
    i = 0
    while i < len(parts):
        j, size = i, 0
        while j < len(parts) and j - i < BATCH_MESSAGES and (j == i or size < BATCH_BYTES):
            size += len(parts[j][1])
            j += 1
        chunk = parts[i:j]
        i = j
        shas = [repo.sha256_text(t) for _, t in chunk]
        known = _stored_by_sha(engine, sorted(set(shas)))
        batch = [
            _prepare(
                text,
                line,
                source=source,
                strict=strict,
                limit=limit,
                decoder=decoder,
                known=known,
                sha=sha,
            )
            for (line, text), sha in zip(chunk, shas, strict=True)
        ]
        with lock():
            try:
                results = _commit_batch(engine, batch, source, audit_actor)
            except (GatewayError, SQLAlchemyError):  # each message again, on its own
                results = [_commit_one(engine, p, source, audit_actor) for p in batch]
        yield from results


def ingest_message(
    engine: Engine,
    text: str,
    *,
    source: str | None = None,
    start_line: int = 1,
    strict: bool = False,
    max_bytes: int | None = None,
    decoder: Decoder | None = None,
    audit_actor: str | None = None,
    write_lock: WriteLock | None = None,
) -> IngestResult:
    """Ingest the text of one message (see the module docstring)."""
    limit = max_bytes if max_bytes is not None else max_bytes_default()
    [result] = _ingest_parts(
        engine,
        [(start_line, text)],
        source=source,
        strict=strict,
        limit=limit,
        decoder=decoder or adatp3_decoder,
        audit_actor=audit_actor,
        write_lock=write_lock,
    )
    return result


def _limit_rejection(
    engine: Engine,
    text: str,
    size: int,
    limit: int,
    source: str | None,
    audit_actor: str | None = None,
) -> IngestResult:
    err = LimitError(
        f"input of {size} bytes is over the limit of {limit} bytes",
        source=source,
        rule="size limit (--max-bytes / GATEWAY_MAX_MESSAGE_BYTES)",
        expected=f"<= {limit} bytes",
        got=size,
    )
    head = text.encode("utf-8", "surrogatepass")[:REJECTED_HEAD_BYTES]
    return _reject(
        engine,
        head.decode("utf-8", "replace"),
        [err.to_dict()],
        source=source,
        start_line=1,
        sha=repo.sha256_text(text),
        header=None,
        truncated=True,
        size_bytes=size,
        audit_actor=audit_actor,
    )


class IngestOptions(TypedDict, total=False):
    """The keyword options of :func:`ingest_text` (those of :func:`iter_ingest_text`)."""

    source: str | None
    strict: bool
    max_bytes: int | None
    decoder: Decoder | None
    splitter: Callable[[str, str | None], list[tuple[int, str]]] | None
    audit_actor: str | None
    write_lock: WriteLock | None


def ingest_text(engine: Engine, text: str, **options: Unpack[IngestOptions]) -> list[IngestResult]:
    """Ingest every message of ``text``; one :class:`IngestResult` per message, in order.

    ``max_bytes`` (default :data:`DEFAULT_MAX_BYTES` or ``GATEWAY_MAX_MESSAGE_BYTES``) limits
    the whole text; over it, nothing is parsed and one ``rejected`` result carries a
    :class:`~gateway.errors.LimitError` (the rejection record keeps the text's head).

    ``audit_actor``: append an audit record (``message.stored`` / ``message.rejected``) for
    each message taken or rejected, in the same transaction as the message, so a message is
    never stored without its record. ``write_lock``: a context manager factory held around
    each write transaction, never around decoding (the service's SQLite writer lock).
    """
    return list(iter_ingest_text(engine, text, **options))


def iter_ingest_text(
    engine: Engine,
    text: str,
    *,
    source: str | None = None,
    strict: bool = False,
    max_bytes: int | None = None,
    decoder: Decoder | None = None,
    splitter: Callable[[str, str | None], list[tuple[int, str]]] | None = None,
    audit_actor: str | None = None,
    write_lock: WriteLock | None = None,
) -> Iterator[IngestResult]:
    """As :func:`ingest_text`, yielding results batch by batch as they are committed."""
    limit = max_bytes if max_bytes is not None else max_bytes_default()
    lock = write_lock or contextlib.nullcontext
    size = len(text) if text.isascii() else len(text.encode("utf-8", "surrogatepass"))
    if size > limit:
        with lock():
            yield _limit_rejection(engine, text, size, limit, source, audit_actor)
        return
    try:
        parts = (splitter or _split)(text, source)
    except GatewayError as exc:
        with lock():
            r = _reject(
                engine,
                text,
                _error_dicts(exc, source, 1),
                source=source,
                start_line=1,
                sha=repo.sha256_text(text),
                header=None,
                audit_actor=audit_actor,
            )
        yield r
        return
    if not parts:
        err = ParseError("no message in the input", source=source, rule="ADATP3-EMPTY")
        with lock():
            r = _reject(
                engine,
                text,
                [err.to_dict()],
                source=source,
                start_line=1,
                sha=repo.sha256_text(text),
                header=None,
                audit_actor=audit_actor,
            )
        yield r
        return
    yield from _ingest_parts(
        engine,
        parts,
        source=source,
        strict=strict,
        limit=limit,
        decoder=decoder or adatp3_decoder,
        audit_actor=audit_actor,
        write_lock=write_lock,
    )


def ingest_bytes(
    engine: Engine,
    data: bytes,
    *,
    source: str | None = None,
    strict: bool = False,
    max_bytes: int | None = None,
    decoder: Decoder | None = None,
    audit_actor: str | None = None,
    write_lock: WriteLock | None = None,
) -> list[IngestResult]:
    """Ingest raw bytes (a file, an upload): UTF-8 text, or one rejection naming the byte
    offset of the first byte that is not. ``audit_actor`` and ``write_lock``: as
    :func:`ingest_text`."""
    limit = max_bytes if max_bytes is not None else max_bytes_default()
    lock = write_lock or contextlib.nullcontext
    if len(data) > limit:
        with lock():
            return [
                _limit_rejection(
                    engine, data.decode("utf-8", "replace"), len(data), limit, source, audit_actor
                )
            ]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        err = ParseError(
            "input is not UTF-8 text",
            source=source,
            offset=exc.start,
            rule="ADATP3-ENCODING",
            got=data[exc.start : exc.start + 1].hex(),
        )
        with lock():
            return [
                _reject(
                    engine,
                    data.decode("utf-8", "replace"),
                    [err.to_dict()],
                    source=source,
                    start_line=1,
                    sha=hashlib.sha256(data).hexdigest(),
                    header=None,
                    size_bytes=len(data),
                    audit_actor=audit_actor,
                )
            ]
    return ingest_text(
        engine,
        text,
        source=source,
        strict=strict,
        max_bytes=limit,
        decoder=decoder,
        audit_actor=audit_actor,
        write_lock=write_lock,
    )


def expand_paths(paths: Iterable[str | Path], *, pattern: str = "*") -> list[Path]:
    """Files named, and the files under folders named whose name matches ``pattern``
    (recursively, sorted, hidden ones skipped). A path that does not exist raises a
    :class:`~gateway.errors.GatewayError` naming it."""
    out: list[Path] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            out += sorted(
                f
                for f in path.rglob(pattern)
                if f.is_file()
                and not any(part.startswith(".") for part in f.relative_to(path).parts)
            )
        elif path.is_file():
            out.append(path)
        else:
            raise GatewayError(f"no such file or folder: {path}", source=str(path), rule="PATH")
    return out


def ingest_file(
    engine: Engine,
    path: str | Path,
    *,
    strict: bool = False,
    max_bytes: int | None = None,
    decoder: Decoder | None = None,
) -> list[IngestResult]:
    """Ingest one file. An over-limit file is not read beyond the head kept for the record."""
    path = Path(path)
    limit = max_bytes if max_bytes is not None else max_bytes_default()
    size = path.stat().st_size
    if size > limit:
        digest = hashlib.sha256()
        with open(path, "rb") as fh:
            head = fh.read(REJECTED_HEAD_BYTES)
            digest.update(head)
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                digest.update(chunk)
        err = LimitError(
            f"file of {size} bytes is over the limit of {limit} bytes",
            source=str(path),
            rule="size limit (--max-bytes / GATEWAY_MAX_MESSAGE_BYTES)",
            expected=f"<= {limit} bytes",
            got=size,
        )
        return [
            _reject(
                engine,
                head.decode("utf-8", "replace"),
                [err.to_dict()],
                source=str(path),
                start_line=1,
                sha=digest.hexdigest(),
                header=None,
                truncated=True,
                size_bytes=size,
            )
        ]
    return ingest_bytes(
        engine,
        path.read_bytes(),
        source=str(path),
        strict=strict,
        max_bytes=limit,
        decoder=decoder,
    )
