"""Who may call what: the ONE role table of the service, and the caller's authentication.

Every route of the application has exactly one entry in :data:`ROLE_RULES`, keyed by
``(METHOD, path template)``; ``create_app`` refuses to build an application with a route that
has none, or whose rule is an empty role set or names an unknown role (:func:`bad_rules`), and
a request to a route missing from the table is refused (deny by default).
:data:`PUBLIC` marks the only routes without a token (health, readiness, the OpenAPI document,
the console's static files, sign-in). It is a sentinel of its own, not an empty role set: an
empty set would allow no one, and a rule left empty by mistake must not open a route to all.

A caller authenticates with an API token (``Authorization: Bearer TOKEN`` or ``X-API-Token``)
or with the console's session cookie (``gw_session``, gateway/app/sessions.py); the same rule
applies to both. A request that carries a token is judged by the token alone. A
state-changing request (POST, PUT, PATCH, DELETE) authenticated by the cookie must also carry
``X-CSRF-Token`` equal to the session's CSRF token (403 else): a page of another site can make
the browser send the cookie, but cannot read the token.
"""

from __future__ import annotations

import enum
from typing import Final, Literal

from fastapi import HTTPException, Request

from gateway.app import sessions
from gateway.app.users import Principal, authenticate
from gateway.store.service import ROLES


class Access(enum.Enum):
    """Rules that are not a set of roles."""

    #: no token needed
    PUBLIC = "public"


PUBLIC: Final = Access.PUBLIC
Rule = frozenset[str] | Literal[Access.PUBLIC]

ALL = frozenset({"viewer", "planner", "approver", "operator", "admin"})
PLANNING = frozenset({"planner", "admin"})
APPROVAL = frozenset({"approver", "admin"})
OPERATIONS = frozenset({"operator", "admin"})
INTAKE = frozenset({"planner", "operator", "admin"})
EXPORTING = frozenset({"planner", "approver", "operator", "admin"})
ADMIN = frozenset({"admin"})

#: (method, path) -> roles allowed. PUBLIC = no token needed.
ROLE_RULES: dict[tuple[str, str], Rule] = {
    ("GET", "/health"): PUBLIC,
    ("GET", "/ready"): PUBLIC,
    ("GET", "/openapi.json"): PUBLIC,
    ("GET", "/metrics"): ALL,
    ("GET", "/whoami"): ALL,
    # the web console: its static files, sign-in (the token is in the body) and its session
    ("GET", "/"): PUBLIC,
    ("GET", "/assets/{path}"): PUBLIC,
    ("POST", "/session"): PUBLIC,
    ("GET", "/session"): ALL,
    ("DELETE", "/session"): ALL,
    ("GET", "/console/config"): ALL,
    # tasking intake and queries
    ("POST", "/ingest"): INTAKE,
    ("GET", "/messages"): ALL,
    ("GET", "/missions"): ALL,
    ("GET", "/missions/{mission_number}"): ALL,
    ("GET", "/airspaces"): ALL,
    # plans
    ("GET", "/plans"): ALL,
    ("POST", "/plans"): PLANNING,
    ("POST", "/plans/from-mission"): PLANNING,
    ("GET", "/plans/{plan_id}"): ALL,
    ("GET", "/plans/{plan_id}/versions"): ALL,
    ("GET", "/plans/{plan_id}/versions/{version}"): ALL,
    ("GET", "/plans/{plan_id}/versions/{version}/checks"): ALL,
    ("GET", "/plans/{plan_id}/versions/{version}/profile"): ALL,
    ("POST", "/plans/{plan_id}/versions"): PLANNING,
    ("POST", "/plans/{plan_id}/revise"): PLANNING,
    ("POST", "/plans/{plan_id}/check"): PLANNING | APPROVAL,
    ("POST", "/plans/{plan_id}/submit"): PLANNING,
    ("POST", "/plans/{plan_id}/approve"): APPROVAL,
    ("POST", "/plans/{plan_id}/reject"): APPROVAL,
    ("GET", "/plans/{plan_id}/classification"): ALL,
    ("GET", "/plans/{plan_id}/export/{fmt}"): EXPORTING,
    # files, uploads, video, jobs, recordings
    ("GET", "/files"): OPERATIONS | PLANNING,
    ("POST", "/files"): OPERATIONS | PLANNING,
    ("POST", "/uploads"): OPERATIONS,
    ("GET", "/uploads/{job_id}"): ALL,
    ("POST", "/uploads/{job_id}/cancel"): OPERATIONS,
    ("GET", "/uploads/{job_id}/recording"): OPERATIONS,
    ("POST", "/video/klv-insert"): OPERATIONS,
    ("POST", "/video/still"): OPERATIONS,
    ("POST", "/video/publish"): OPERATIONS,
    ("POST", "/tak"): OPERATIONS,
    ("GET", "/jobs"): ALL,
    ("POST", "/jobs"): ADMIN,
    ("GET", "/jobs/{job_id}"): ALL,
    ("POST", "/jobs/{job_id}/cancel"): OPERATIONS,
    ("GET", "/jobs/{job_id}/outputs"): ALL,
    ("GET", "/jobs/{job_id}/outputs/{name}"): OPERATIONS,
    ("GET", "/jobs/{job_id}/outputs/{name}/track"): OPERATIONS,
    ("GET", "/recordings"): OPERATIONS,
    # administration
    ("GET", "/users"): ADMIN,
    ("POST", "/users"): ADMIN,
    ("POST", "/users/{name}/revoke"): ADMIN,
    ("POST", "/users/{name}/tokens"): ADMIN,
    ("GET", "/consumers"): ADMIN | EXPORTING,
    ("POST", "/consumers"): ADMIN,
    # vehicle links: every role that watches uploads sees where they go; admins register them
    ("GET", "/vehicles"): ALL,
    ("GET", "/vehicles/{name}"): ALL,
    ("POST", "/vehicles"): ADMIN,
    ("DELETE", "/vehicles/{name}"): ADMIN,
    ("GET", "/audit"): ADMIN,
    ("GET", "/audit/verify"): ADMIN,
    ("GET", "/audit/head"): ADMIN,
    ("GET", "/inbox"): ADMIN | INTAKE,
    # the event feed (server-sent events, filtered by the caller's clearance)
    ("GET", "/events"): ALL,
}


#: methods that change nothing: no CSRF token needed with the session cookie
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


def bad_rules(rules: dict[tuple[str, str], Rule] | None = None) -> list[str]:
    """What is wrong with the role table: an empty role set (it would allow no one; a rule
    meant to be public says PUBLIC), a role that does not exist, a rule of another type."""
    out = []
    for key, rule in sorted((rules if rules is not None else ROLE_RULES).items()):
        if rule is PUBLIC:
            continue
        if not isinstance(rule, frozenset):
            out.append(f"{key}: rule {rule!r} is neither PUBLIC nor a set of roles")
        elif not rule:
            out.append(f"{key}: empty role set (PUBLIC is the rule of an open route)")
        elif not rule <= set(ROLES):
            out.append(f"{key}: unknown roles {sorted(rule - set(ROLES))}")
    return out


def bearer(request: Request) -> str | None:
    h = request.headers.get("authorization")
    if h and h[:7].lower() == "bearer ":
        return h[7:].strip()
    return request.headers.get("x-api-token")


def route_path(route: object) -> str | None:
    """The path template of a route as the role table and the OpenAPI document name it
    (``/assets/{path}`` for ``/assets/{path:path}``)."""
    return getattr(route, "path_format", None) or getattr(route, "path", None)


def _unauthenticated(clear_cookie: bool) -> HTTPException:
    headers = {"WWW-Authenticate": "Bearer"}
    if clear_cookie:  # a dead session cookie: the browser may forget it
        headers["Set-Cookie"] = f"{sessions.COOKIE}=; Max-Age=0; Path=/; HttpOnly; SameSite=Strict"
    return HTTPException(
        401,
        detail={
            "message": "a valid API token (Authorization: Bearer TOKEN) or console session "
            "is needed"
        },
        headers=headers,
    )


def authorize(request: Request) -> Principal | None:
    """FastAPI dependency of every route: look up the route's rule, authenticate the caller
    (token, else session cookie with its CSRF check), check the role."""
    route = request.scope.get("route")
    path = route_path(route)
    rule = ROLE_RULES.get((request.method, path)) if path else None
    if rule is None and request.method == "HEAD" and path:
        rule = ROLE_RULES.get(("GET", path))
    if rule is None:
        raise HTTPException(403, detail={"message": "no role rule for this endpoint"})
    if rule is PUBLIC:
        return None
    engine = request.app.state.engine
    token = bearer(request)
    session = None
    if token is not None:
        principal = authenticate(engine, token)
    else:
        cookie = request.cookies.get(sessions.COOKIE)
        if cookie is not None:
            session = sessions.lookup(
                engine, cookie, idle_s=request.app.state.settings.session_idle_s
            )
        principal = session.principal if session is not None else None
        if principal is None:
            raise _unauthenticated(clear_cookie=cookie is not None)
    if principal is None:
        raise _unauthenticated(clear_cookie=False)
    request.state.principal = principal  # also for the audit record of a refusal
    request.state.session = session
    if (
        session is not None
        and request.method not in SAFE_METHODS
        and not sessions.csrf_ok(session, request.headers.get(sessions.CSRF_HEADER))
    ):
        raise HTTPException(
            403,
            detail={
                "message": f"{request.method} with the session cookie needs header "
                f"{sessions.CSRF_HEADER} (the csrf_token of POST /session)",
                "rule": "csrf",
            },
        )
    if not isinstance(rule, frozenset) or principal.role not in rule:
        raise HTTPException(
            403,
            detail={
                "message": f"role {principal.role} may not {request.method} {path}",
                "allowed": sorted(rule) if isinstance(rule, frozenset) else [],
            },
        )
    return principal


def app_operations(app) -> set[tuple[str, str]]:  # type: ignore[no-untyped-def]
    """Every (METHOD, path) the application serves: the operations of its OpenAPI document
    plus the plain routes outside it (the document itself)."""
    ops = {
        (m.upper(), path)
        for path, item in app.openapi().get("paths", {}).items()
        for m in item
        if m.upper() in ("GET", "POST", "PUT", "PATCH", "DELETE")
    }
    for r in app.routes:
        for m in getattr(r, "methods", None) or ():
            if m != "HEAD":
                ops.add((m, route_path(r)))
    return ops


def routes_without_rule(app) -> list[tuple[str, str]]:  # type: ignore[no-untyped-def]
    """Routes of ``app`` that have no entry in :data:`ROLE_RULES`."""
    return sorted(op for op in app_operations(app) if op not in ROLE_RULES)
