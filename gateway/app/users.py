"""Users, roles, API tokens and consumers of the service (also used by ``gateway users`` and
``gateway consumers``).

A token is 32 random bytes (``secrets.token_urlsafe``) prefixed ``gw_``; it is shown once and
only its SHA-256 is stored. Revocation marks the token (or disables the user) in the database,
and every request looks the token up again, so it takes effect on the next request on every
service instance. Every change is audited.
"""

from __future__ import annotations

import hashlib
import re
import secrets
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import bindparam, select
from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from gateway.app import audit
from gateway.app.service_lists import (  # the listings, without the ORM
    consumer_endpoints,
    consumer_json,
)
from gateway.app.service_lists import list_consumers as list_consumers
from gateway.app.service_lists import list_users as list_users
from gateway.errors import StoreError, ValidationError
from gateway.model.classification import Classification, Level
from gateway.store.base import StoreSession
from gateway.store.service import ROLES, ConsumerEndpointRow, ConsumerRow, TokenRow, UserRow

TOKEN_PREFIX = "gw_"
#: full-string match: ``\Z`` (``$`` would also accept ``admin2\n``)
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._@-]{0,127}\Z")


@dataclass(slots=True, frozen=True)
class Principal:
    """Who is calling: the user behind a valid token."""

    user_id: int
    name: str
    role: str
    token_id: int | None = None
    #: who minted the token for this user, when someone else did (an admin reset): the
    #: two-person rule treats that issuer as acting too
    issued_by: str | None = None


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def _check_name(name: str, what: str = "user") -> str:
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValidationError(
            f"bad {what} name {name!r}",
            field="name",
            rule="1-128 characters: letters, digits, . _ @ - (not first)",
            got=name,
        )
    return name


def _check_role(role: str) -> str:
    if role not in ROLES:
        raise ValidationError(
            f"unknown role {role!r}", field="role", expected="|".join(ROLES), got=role
        )
    return role


def _new_token(s: Session, user: UserRow, issued_by: str | None = None) -> str:
    token = TOKEN_PREFIX + secrets.token_urlsafe(32)
    s.add(
        TokenRow(
            user_id=user.id,
            token_sha256=hash_token(token),
            prefix=token[:10],
            created_at=datetime.now(UTC),
            issued_by=issued_by if issued_by and issued_by != user.name else None,
        )
    )
    s.flush()
    return token


def add_user(engine: Engine, name: str, role: str, *, by: str = "system") -> str:
    """Add a user and return its first API token (shown once, stored hashed)."""
    _check_name(name)
    _check_role(role)
    try:
        with StoreSession(engine) as s, s.begin():
            u = UserRow(
                name=name, role=role, active=True, created_at=datetime.now(UTC), created_by=by
            )
            s.add(u)
            s.flush()
            token = _new_token(s, u)
            audit.append_in(s, by, "user.added", target=f"user:{name}", details={"role": role})
            return token
    except IntegrityError:
        raise StoreError(
            f"user {name!r} exists", field="name", rule="user names are unique", got=name
        ) from None


def _require_user(s: Session, name: str) -> UserRow:
    u = s.scalar(select(UserRow).where(UserRow.name == name))
    if u is None:
        raise StoreError(f"no user {name!r}", field="name", rule="user exists", got=name)
    return u


def issue_token(engine: Engine, name: str, *, by: str = "system") -> str:
    """Another token for ``name``. Minted by someone else (``by``, an admin reset) the token is
    marked as issued by ``by``: whatever it is used for, the two-person rule counts ``by`` as
    acting too, so an admin cannot approve their own plan through a token minted for an
    approver."""
    with StoreSession(engine) as s, s.begin():
        u = _require_user(s, name)
        if not u.active:
            raise StoreError(
                f"user {name!r} is disabled", field="name", rule="tokens for active users only"
            )
        token = _new_token(s, u, issued_by=by)
        audit.append_in(
            s,
            by,
            "user.token_issued",
            target=f"user:{name}",
            details={"issued_by": by if by != name else None},
        )
        return token


def set_role(engine: Engine, name: str, role: str, *, by: str = "system") -> None:
    _check_role(role)
    with StoreSession(engine) as s, s.begin():
        u = _require_user(s, name)
        old = u.role
        u.role = role
        audit.append_in(
            s, by, "user.role_changed", target=f"user:{name}", details={"from": old, "to": role}
        )


def revoke(engine: Engine, name: str, *, by: str = "system", disable: bool = True) -> int:
    """Revoke every token of ``name`` (and disable the user), which ends every console session
    of the user too; returns how many tokens."""
    now = datetime.now(UTC)
    with StoreSession(engine) as s, s.begin():
        u = _require_user(s, name)
        n = 0
        for t in s.scalars(
            select(TokenRow).where(TokenRow.user_id == u.id, TokenRow.revoked_at.is_(None))
        ):
            t.revoked_at = now
            n += 1
        if disable:
            u.active = False
        from gateway.app.sessions import end_all_in

        # every session was made from one of these tokens: it ends with them
        ended = end_all_in(s, u.id, reason="revoked", now=now)
        audit.append_in(
            s,
            by,
            "user.revoked",
            target=f"user:{name}",
            details={"tokens": n, "disabled": disable, "sessions": ended},
        )
        return n


def delete_user(engine: Engine, name: str, *, by: str = "system") -> int:
    """Delete user ``name`` and every token of it (revoked first, then gone with the user:
    the token rows reference the user with ``ON DELETE CASCADE``, and authentication joins
    the user row, so a token whose user row is gone never authenticates). Audited; returns
    how many live tokens were revoked."""
    now = datetime.now(UTC)
    with StoreSession(engine) as s, s.begin():
        u = _require_user(s, name)
        n = 0
        for t in s.scalars(select(TokenRow).where(TokenRow.user_id == u.id)):
            if t.revoked_at is None:
                t.revoked_at = now
                n += 1
            s.delete(t)
        role = u.role
        s.delete(u)
        audit.append_in(
            s, by, "user.deleted", target=f"user:{name}", details={"tokens": n, "role": role}
        )
        return n


_TOKEN_LOOKUP = (
    select(TokenRow.id, UserRow.id, UserRow.name, UserRow.role, TokenRow.issued_by)
    .join(UserRow, UserRow.id == TokenRow.user_id)
    .where(
        TokenRow.token_sha256 == bindparam("h"),
        TokenRow.revoked_at.is_(None),
        UserRow.active.is_(True),
    )
)


def authenticate(engine: Engine, token: str | None) -> Principal | None:
    """The user behind ``token``, or None (unknown, revoked, disabled user)."""
    if not token or not token.startswith(TOKEN_PREFIX) or len(token) > 200:
        return None
    h = hash_token(token)
    # Core on a pooled connection, statement built once: this runs on every request, and the
    # look-up is on the database each time (a revocation counts on the very next request)
    with engine.connect() as conn:
        row = conn.execute(_TOKEN_LOOKUP, {"h": h}).first()
    if row is None:
        return None
    tid, uid, name, role, issued_by = row
    return Principal(user_id=uid, name=name, role=role, token_id=tid, issued_by=issued_by)


# --------------------------------------------------------------------------- consumers


def parse_clearance(text: str) -> Level:
    try:
        return Level.parse(text)
    except ValueError:
        raise ValidationError(
            f"unknown clearance {text!r}",
            field="clearance",
            expected="UNCLASSIFIED|RESTRICTED|CONFIDENTIAL|SECRET|TOP SECRET",
            got=text,
        ) from None


_UDP_ENDPOINT = re.compile(r"udp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):(\d{1,5})(?:[/?].*)?\Z")


def normalise_endpoint(url: str, *, field: str = "endpoint") -> str:
    """``udp://HOST:PORT`` (query options such as ``?ttl=`` dropped, host lower case): the form
    endpoints are registered and compared in. The host is compared as written (no DNS look-up:
    register the address you publish to)."""
    m = _UDP_ENDPOINT.match((url or "").strip())
    if m is None or not 0 < int(m[2]) < 65536:
        raise ValidationError(
            f"bad endpoint {url!r}",
            field=field,
            rule="udp://HOST:PORT (port 1..65535)",
            got=url,
        )
    return f"udp://{m[1].lower()}:{int(m[2])}"


def add_consumer(
    engine: Engine,
    name: str,
    clearance: str,
    *,
    releasability: list[str] | None = None,
    endpoint: str | None = None,
    endpoints: list[str] | None = None,
    by: str = "system",
) -> dict[str, Any]:
    """Register a consumer with its clearance, the nations / organisations it belongs to and
    the endpoints its products may be published to (``udp://HOST:PORT``; none: nothing can be
    published to it, exports still can)."""
    _check_name(name, "consumer")
    level = parse_clearance(clearance)
    rel = sorted({r.strip().upper() for r in (releasability or []) if r.strip()})
    urls: list[str] = []
    for u in ([endpoint] if endpoint else []) + list(endpoints or []):
        n = normalise_endpoint(u)
        if n not in urls:
            urls.append(n)
    try:
        with StoreSession(engine) as s, s.begin():
            c = ConsumerRow(
                name=name,
                clearance=level.name,
                releasability=rel,
                endpoint=urls[0] if urls else None,
                created_at=datetime.now(UTC),
            )
            s.add(c)
            s.flush()
            for u in urls:
                s.add(ConsumerEndpointRow(consumer_id=c.id, url=u))
            s.flush()
            audit.append_in(
                s,
                by,
                "consumer.added",
                target=f"consumer:{name}",
                details={"clearance": level.name, "releasability": rel, "endpoints": urls},
            )
            return consumer_json(c, urls)
    except IntegrityError:
        raise StoreError(
            f"consumer {name!r} exists", field="name", rule="consumer names are unique"
        ) from None


def get_consumer(engine: Engine, name: str) -> tuple[dict[str, Any], Classification]:
    """The consumer and its clearance as a :class:`Classification` (what it may receive)."""
    with StoreSession(engine) as s:
        c = s.scalar(select(ConsumerRow).where(ConsumerRow.name == name))
        if c is None:
            raise StoreError(
                f"no consumer {name!r}", field="consumer", rule="consumer registered", got=name
            )
        d = consumer_json(c, consumer_endpoints(s, [c.id])[c.id])
    return d, Classification(
        level=Level[d["clearance"]], marking=d["clearance"], releasable_to=d["releasability"]
    )
