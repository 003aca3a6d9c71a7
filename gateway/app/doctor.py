"""Is this installation sound? The checks behind ``gateway doctor`` (and, later, a service
endpoint): one :class:`Check` per concern, each problem with how to fix it.

Required (a ``fail`` makes the report unhealthy): the migrations are there, the settings load,
the database answers at the schema revision the code expects, the audit chain (and the anchors
given) verifies, the service's data folder and its ``files/`` and ``jobs/`` are writable, the
approval-seal key (when present) is a readable file nobody else may read, and every optional
part that the settings switch on (a PostgreSQL URL needs psycopg, a NATS URL a server that
answers, a terrain folder a folder). Optional parts that are not configured are reported as
present or absent (``info`` / ``warn``) and never fail the report.
"""

from __future__ import annotations

import importlib
import os
import shutil
import socket
import stat
import sys
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from sqlalchemy.exc import ArgumentError, SQLAlchemyError

from gateway.errors import GatewayError

STATUSES = ("ok", "info", "warn", "fail")
#: executables the optional parts use, first found wins
CHROMIUM = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")


@dataclass(slots=True)
class Check:
    name: str
    status: str
    message: str
    fix: str | None = None
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "status": self.status, "message": self.message}
        if self.fix:
            d["fix"] = self.fix
        if self.details:
            d["details"] = self.details
        return d


@dataclass(slots=True)
class Report:
    checks: list[Check] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not any(c.status == "fail" for c in self.checks)

    def add(self, *a: Any, **k: Any) -> Check:
        c = Check(*a, **k)
        self.checks.append(c)
        return c

    def to_dict(self) -> dict[str, Any]:
        counts = {s: sum(c.status == s for c in self.checks) for s in STATUSES}
        return {"ok": self.ok, "counts": counts, "checks": [c.to_dict() for c in self.checks]}


# --------------------------------------------------------------------------- settings


def settings_sources(
    config: str | None, overrides: dict[str, Any]
) -> tuple[Any, dict[str, str], str | None]:
    """The service settings as ``gateway serve`` would load them, where each came from
    (``command line``, ``environment GATEWAY_X``, ``file PATH``, ``default``), and the file."""
    from gateway.service.settings import Settings, _read_file

    path = config or os.environ.get("GATEWAY_CONFIG") or None
    settings = Settings.load(path, **overrides)
    in_file = _read_file(Path(path)) if path else {}
    if "gateway" in in_file and isinstance(in_file["gateway"], dict):
        in_file = in_file["gateway"]
    sources: dict[str, str] = {}
    for f in fields(Settings):
        if f.name == "extra":
            continue
        var = "GATEWAY_" + f.name.upper()
        if overrides.get(f.name) is not None:
            sources[f.name] = "command line"
        elif os.environ.get(var):
            sources[f.name] = f"environment {var}"
        elif f.name in in_file:
            sources[f.name] = f"file {path}"
        else:
            sources[f.name] = "default"
    return settings, sources, path


def _shown(name: str, value: Any) -> Any:
    if value is None or isinstance(value, bool | int | float):
        return value
    if name.endswith("url") and "://" in str(value):
        from sqlalchemy.engine import make_url

        try:
            return make_url(str(value)).render_as_string(hide_password=True)
        except (ArgumentError, ValueError):
            return "(unparsable URL)"
    return str(value)


# --------------------------------------------------------------------------- helpers


def _writable_dir(path: Path) -> str | None:
    """None when ``path`` is (or can be made) a folder this process can write in; else why not.
    Probed by writing, so it holds for root too."""
    if path.exists():
        if not path.is_dir():
            return f"{path} is not a folder"
        try:
            with tempfile.NamedTemporaryFile(dir=path, prefix=".doctor-"):
                pass
        except OSError as exc:
            return f"cannot write in {path}: {exc.strerror}"
        return None
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        return f"{path} cannot be created: {parent} is not a folder"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"{path} cannot be created: {parent} is not writable"
    return None


def _setting(settings: Any, name: str) -> Any:
    """A setting another part of the gateway may define (``nats_url``, ``terrain_dir``,
    ``approval_key_file``), else its ``GATEWAY_`` variable."""
    value = getattr(settings, name, None)
    if value in (None, ""):
        value = os.environ.get("GATEWAY_" + name.upper()) or None
    return value


def _nats_answers(url: str, timeout: float = 2.0) -> str:
    """Connect to the NATS server at ``url`` and read its INFO line; raises OSError."""
    first = url.split(",")[0].strip()
    parts = urlsplit(first if "://" in first else f"nats://{first}")
    host, port = parts.hostname or "127.0.0.1", parts.port or 4222
    with socket.create_connection((host, port), timeout=timeout) as s:
        s.settimeout(timeout)
        data = s.recv(4096)
    if not data.startswith(b"INFO "):
        raise OSError(f"{host}:{port} answered, but not as a NATS server")
    return f"{host}:{port}"


# --------------------------------------------------------------------------- checks


def run(
    *,
    db_url: str | None = None,
    config: str | None = None,
    home: str | None = None,
    anchors: Iterable[dict[str, Any]] = (),
) -> Report:
    """Every check; ``db_url`` / ``home`` as given on the command line (they win)."""
    from gateway import __version__

    rep = Report()
    # -- the package and its migrations
    try:
        from gateway.store.database import head_revision, migrations_dir

        head = head_revision()
        rep.add(
            "version",
            "ok",
            f"gateway {__version__}, database schema {head}, Python {sys.version.split()[0]}",
            details={"version": __version__, "schema": head, "migrations": str(migrations_dir())},
        )
    except GatewayError as exc:
        head = None
        rep.add("version", "fail", f"gateway {__version__}: {exc}", fix=exc.rule)

    # -- settings
    try:
        settings, sources, path = settings_sources(config, {"db_url": db_url, "home": home})
    except GatewayError as exc:
        rep.add(
            "settings",
            "fail",
            f"the settings do not load: {exc}",
            fix="correct the settings file ($GATEWAY_CONFIG / --config) or the GATEWAY_* "
            "variable named",
        )
        return rep
    values = {
        f.name: {"value": _shown(f.name, getattr(settings, f.name)), "source": sources[f.name]}
        for f in fields(settings)
        if f.name != "extra"
    }
    rep.add(
        "settings",
        "ok",
        f"loaded ({'file ' + path if path else 'no settings file'}; environment GATEWAY_*; "
        "command line)",
        details={
            "file": path,
            "settings": values,
            "database_url": _shown("url", settings.url),
            "data_dir": str(settings.data_dir),
        },
    )

    url = settings.url
    _check_database(rep, url, head, anchors)
    _check_files(rep, settings, url)
    _check_approval_key(rep, settings)
    _check_optional(rep, settings, url)
    return rep


def _check_database(
    rep: Report, url: str, head: str | None, anchors: Iterable[dict[str, Any]]
) -> None:
    from sqlalchemy import inspect, text
    from sqlalchemy.engine import make_url

    from gateway.store.database import create_db_engine, current_revision, known_revisions

    shown = _shown("url", url)
    try:
        parsed = make_url(url)
    except (ArgumentError, ValueError):
        rep.add("database", "fail", f"not a database URL: {shown}", fix="set --db / GATEWAY_DB_URL")
        return
    if parsed.get_backend_name() == "sqlite" and parsed.database not in (None, "", ":memory:"):
        dbfile = Path(parsed.database).expanduser()
        if not dbfile.exists():
            rep.add(
                "database",
                "warn",
                f"{shown}: not created yet",
                fix="it is created on first use; `gateway db upgrade` creates it now",
            )
            return
    try:
        eng = create_db_engine(url)
    except GatewayError as exc:
        rep.add("database", "fail", str(exc), fix="install the driver the URL names, or fix it")
        return
    try:
        try:
            with eng.connect() as conn:
                conn.execute(text("SELECT 1"))
            rev = current_revision(eng)
            tables = [t for t in inspect(eng).get_table_names() if t != "alembic_version"]
        except (SQLAlchemyError, OSError) as exc:
            rep.add(
                "database",
                "fail",
                f"{shown}: does not answer: {str(exc).splitlines()[0]}",
                fix="start the database server, or correct --db / GATEWAY_DB_URL / db_url",
            )
            return
        rep.add("database", "ok", f"{shown}: reachable ({eng.dialect.name})")
        if rev == head:
            rep.add("schema", "ok", f"at revision {rev}, the one this gateway expects")
        elif rev is None:
            status = "warn" if not tables else "fail"
            rep.add(
                "schema",
                status,
                "no schema revision"
                + (" (empty database)" if not tables else f" but {len(tables)} table(s)"),
                fix="`gateway db upgrade`"
                if not tables
                else "not a gateway database: point --db at the right one",
            )
            return
        elif rev in known_revisions():
            rep.add(
                "schema",
                "fail",
                f"at revision {rev}, this gateway expects {head}",
                fix="`gateway db backup FILE`, then `gateway db upgrade`",
            )
            return
        else:
            rep.add(
                "schema",
                "fail",
                f"at revision {rev}, unknown to this gateway (newest {head}): written by a "
                "newer release",
                fix="install the gateway release that wrote it; never migrate it down",
            )
            return
        _check_audit(rep, eng, anchors)
    finally:
        eng.dispose()


def _check_audit(rep: Report, eng: Any, anchors: Iterable[dict[str, Any]]) -> None:
    from gateway.app.audit_chain import verify  # no ORM (start-up)

    anchors = list(anchors)
    v = verify(eng, anchors)
    what = f"{v.records} record(s)" + (f", {len(anchors)} anchor(s)" if anchors else "")
    if v.ok:
        rep.add("audit", "ok", f"chain intact: {what}", details={"head_seq": v.head_seq})
        return
    first = v.problems[0]
    rep.add(
        "audit",
        "fail",
        f"TAMPERED: {len(v.problems)} problem(s) in {what}; first: seq {first['seq']}: "
        f"{first['message']}",
        fix="`gateway audit verify` lists them; keep this database as evidence and restore the "
        "last good backup (`gateway db restore`)",
        details={"problems": v.problems[:20]},
    )


def _check_files(rep: Report, settings: Any, url: str) -> None:
    from sqlalchemy.engine import make_url

    data = Path(settings.data_dir)
    problems = []
    for p in (data, data / "files", data / "jobs"):
        why = _writable_dir(p)
        if why:
            problems.append(why)
    try:
        parsed = make_url(url)
        if parsed.get_backend_name() == "sqlite" and parsed.database not in (None, "", ":memory:"):
            folder = Path(parsed.database).expanduser().parent
            why = _writable_dir(folder)
            if why:
                problems.append(f"the SQLite file's folder: {why}")
    except (ArgumentError, ValueError):  # reported by the database check
        pass
    if problems:
        rep.add(
            "files",
            "fail",
            "; ".join(problems),
            fix=f"make {data} a folder the service's user owns: mkdir -p {data} && "
            f"chown -R <service user> {data} && chmod u+rwx {data}",
        )
    else:
        rep.add("files", "ok", f"{data}: files/ and jobs/ writable")


def _check_approval_key(rep: Report, settings: Any) -> None:
    from gateway.store.schema import gateway_home

    configured = _setting(settings, "approval_key_file")
    key = Path(configured) if configured else gateway_home() / "approval.key"
    if not key.exists():
        rep.add(
            "approval_key",
            "warn",
            f"{key}: absent; it will be created on first approval (32 random bytes, mode 0600)",
            fix=f"or create it now: (umask 077; head -c 32 /dev/urandom > {key})",
        )
        return
    if not key.is_file():
        rep.add("approval_key", "fail", f"{key} is not a file", fix=f"remove {key}")
        return
    mode = stat.S_IMODE(key.stat().st_mode)
    try:
        size = len(key.read_bytes())
    except OSError as exc:
        rep.add(
            "approval_key",
            "fail",
            f"{key}: cannot be read: {exc.strerror}",
            fix=f"chown <service user> {key} && chmod 600 {key}",
        )
        return
    if mode & 0o077:
        rep.add(
            "approval_key",
            "fail",
            f"{key}: mode {mode:04o}, readable by others than its owner",
            fix=f"chmod 600 {key} (and consider the key disclosed: rotate it)",
        )
        return
    if size != 32:
        rep.add(
            "approval_key",
            "warn",
            f"{key}: {size} bytes, not the 32 random bytes expected",
            fix=f"check {key} is the approval-seal key",
        )
        return
    rep.add("approval_key", "ok", f"{key}: readable by its owner only (mode {mode:04o})")


def _module(name: str) -> str | None:
    try:
        mod = importlib.import_module(name)
    except ImportError:
        return None
    return str(getattr(mod, "__version__", "present"))


def _check_optional(rep: Report, settings: Any, url: str) -> None:
    pg = url.startswith("postgresql")
    ver = _module("psycopg")
    if ver:
        rep.add("psycopg", "ok", f"PostgreSQL driver psycopg {ver}")
    else:
        rep.add(
            "psycopg",
            "fail" if pg else "info",
            "PostgreSQL driver psycopg absent" + (" and the database is PostgreSQL" if pg else ""),
            fix="pip install 'psycopg[binary]'",
        )

    nats_url = _setting(settings, "nats_url")
    nats_py = _module("nats")
    if nats_url:
        try:
            where = _nats_answers(str(nats_url))
            rep.add("nats", "ok", f"NATS server answers at {where}" + _py("nats-py", nats_py))
        except OSError as exc:
            rep.add(
                "nats",
                "fail",
                f"NATS server at {nats_url} does not answer: {exc}",
                fix="start nats-server there, or correct nats_url / GATEWAY_NATS_URL",
            )
    else:
        server = shutil.which("nats-server")
        rep.add(
            "nats",
            "info",
            "not configured (nats_url / GATEWAY_NATS_URL unset)"
            + _py("nats-py", nats_py)
            + (f"; nats-server at {server}" if server else ""),
        )

    terrain = _setting(settings, "terrain_dir")
    if terrain:
        t = Path(str(terrain))
        if t.is_dir() and os.access(t, os.R_OK | os.X_OK):
            n = sum(1 for _ in t.iterdir())
            rep.add("terrain", "ok", f"terrain folder {t}: {n} entr{'y' if n == 1 else 'ies'}")
        else:
            rep.add(
                "terrain",
                "fail",
                f"terrain folder {t} is not a readable folder",
                fix="correct terrain_dir / GATEWAY_TERRAIN_DIR, or unset it",
            )
    else:
        rep.add("terrain", "info", "no terrain folder configured (terrain_dir unset)")

    for name, exes, use in (
        ("chromium", CHROMIUM, "screenshots"),
        ("ffmpeg", ("ffmpeg",), "external video tools (PyAV has its own FFmpeg libraries)"),
        ("tshark", ("tshark",), "the Wireshark dissector of DLI recordings"),
    ):
        found = next((p for p in map(shutil.which, exes) if p), None)
        if found:
            rep.add(name, "ok", f"{found} ({use})")
        else:
            rep.add(name, "info", f"absent: not needed except for {use}")


def _py(label: str, ver: str | None) -> str:
    return f"; {label} {ver}" if ver else f"; {label} not installed"
