"""Approval seals: an HMAC-SHA256 over what an approval says, with a key kept outside the
database.

The seal of an approved version is ``HMAC-SHA256(key, canonical JSON of {plan id, version,
content SHA-256, authors, approver, approval time})``. It is written by the approval and
checked by every action that lets a plan leave the gateway (export, upload, KLV jobs that take
a plan) and by ``gateway audit verify``. Someone who can write the database but not read the
key cannot make a seal: an edited approved content (with its hash recomputed), a draft whose
status was flipped to ``approved``, or an approval copied onto another version is refused, and
the refusal names the plan and the version.

The key: setting ``approval_key_file`` (environment ``GATEWAY_APPROVAL_KEY_FILE``), default
``$GATEWAY_HOME/approval.key`` (the service's ``--home``). When missing it is created on first
use: 32 random bytes, mode 0600, atomically (two processes starting together end up with the
same key). A key file that is not exactly 32 bytes is refused.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path

from gateway.errors import StoreError

KEY_BYTES = 32
ENV = "GATEWAY_APPROVAL_KEY_FILE"
RULE = "only an approved version with a valid approval seal leaves the gateway"


def key_path(explicit: str | os.PathLike[str] | None = None, *, home: Path | None = None) -> Path:
    """``explicit``, else ``$GATEWAY_APPROVAL_KEY_FILE``, else ``HOME/approval.key`` with
    ``home`` (the service's data folder) or ``$GATEWAY_HOME``."""
    if explicit:
        return Path(explicit)
    env = os.environ.get(ENV)
    if env:
        return Path(env)
    if home is None:
        from gateway.store.schema import gateway_home

        home = gateway_home()
    return Path(home) / "approval.key"


def load_key(path: str | os.PathLike[str] | None = None, *, create: bool = True) -> bytes:
    """The key at ``path`` (see :func:`key_path`), created (0600) when missing and
    ``create``."""
    p = key_path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        if not create:
            raise StoreError(
                f"no approval key at {p}", field="approval_key_file", rule="approval key file"
            ) from None
        data = _create(p)
    except OSError as exc:
        raise StoreError(
            f"cannot read the approval key {p}: {exc}",
            field="approval_key_file",
            rule="approval key file",
        ) from None
    if len(data) != KEY_BYTES:
        raise StoreError(
            f"approval key {p} holds {len(data)} bytes, not {KEY_BYTES}",
            field="approval_key_file",
            rule="approval key: 32 random bytes",
            got=len(data),
        )
    return data


def _create(p: Path) -> bytes:
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.{secrets.token_hex(4)}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        os.write(fd, secrets.token_bytes(KEY_BYTES))
        os.fsync(fd)
    finally:
        os.close(fd)
    try:
        os.link(tmp, p)  # atomic, and never over a key another process made first
    except FileExistsError:
        pass
    finally:
        os.unlink(tmp)
    return p.read_bytes()


def _time(t: datetime) -> str:
    t = t.replace(tzinfo=UTC) if t.tzinfo is None else t.astimezone(UTC)
    return t.strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def seal(
    key: bytes,
    *,
    plan_id: int,
    version: int,
    content_sha256: str,
    authors: Iterable[str],
    approver: str,
    approved_at: datetime,
) -> str:
    """The seal (hex) of one approval."""
    body = {
        "plan_id": int(plan_id),
        "version": int(version),
        "content_sha256": content_sha256,
        "authors": sorted(set(authors)),
        "approver": approver,
        "approved_at": _time(approved_at),
    }
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hmac.new(key, text.encode("utf-8"), hashlib.sha256).hexdigest()


def row_seal(key: bytes, row) -> str:  # type: ignore[no-untyped-def]
    """The seal a plan version (a Core row or the ORM's ``PlanVersionRow``) should carry."""
    from gateway.store.plan_tables import version_authors

    return seal(
        key,
        plan_id=row.plan_id,
        version=row.version,
        content_sha256=row.content_sha256,
        authors=version_authors(row),
        approver=row.approved_by or "",
        approved_at=row.approved_at or datetime.fromtimestamp(0, UTC),
    )


def seal_problem(key: bytes, row) -> str | None:  # type: ignore[no-untyped-def]
    """Why the approved version ``row`` may not leave, or None: its content must match its
    hash and its seal the approval."""
    from gateway.store.plan_tables import content_hash

    if row.status != "approved":
        return f"is {row.status}, not approved"
    if content_hash(row.content) != row.content_sha256:
        return "content does not match its recorded SHA-256 (edited in the database?)"
    if not row.approval_seal:
        return (
            "is marked approved but carries no approval seal (approved before seals existed, "
            "or its status was set in the database): approve it again"
        )
    if not row.approved_by or row.approved_at is None:
        return "is marked approved without an approver and a time"
    if not hmac.compare_digest(row.approval_seal, row_seal(key, row)):
        return (
            "approval seal does not match its plan, version, content, authors, approver and "
            "time (edited or copied in the database?)"
        )
    return None


def require_sealed(key: bytes, row) -> None:  # type: ignore[no-untyped-def]
    """Refuse (:class:`StoreError`, HTTP 409) an approved version whose seal does not hold."""
    why = seal_problem(key, row)
    if why is not None:
        raise StoreError(
            f"plan {row.plan_id} version {row.version} {why}",
            field="approval_seal",
            rule=RULE,
            expected="a sealed approved version",
            got=f"plan {row.plan_id} version {row.version}",
        )
