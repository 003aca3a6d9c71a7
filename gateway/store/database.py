"""Opening the mission database and migrating it (Alembic, configured in code).

The migration scripts live in the repository's ``db/`` folder (``db/env.py``,
``db/versions/``); the wheel and the sdist carry the same files as the package
``gateway.store.migrations`` (setup.py maps that package onto ``db/``), so an installed gateway
finds them beside this module and a source tree (``pip install -e .``) in ``db/``. The Alembic
configuration is built here, so ``gateway db upgrade`` works from any working directory and no
``alembic.ini`` is needed. ``alembic`` on the command line can still be used with ``-c``
pointing at a config whose ``script_location`` is that folder.

A database at a revision this code does not know (written by a newer release) is refused:
never migrated down, never used (:func:`check_known_revision`).

Where a database stands is read without Alembic (start-up time of every command, issue 12
§6): :func:`current_revision` selects the ``alembic_version`` row, :func:`head_revision` and
:func:`known_revisions` read the ``revision`` / ``down_revision`` lines of the scripts. Opening
a database at the head (:func:`open_database`), ``gateway db current`` and ``doctor`` use
them; Alembic is imported to migrate.
"""

from __future__ import annotations

import ast
import contextlib
import functools
import os
import re
from collections.abc import Iterator
from pathlib import Path

from sqlalchemy import create_engine, inspect, text
from sqlalchemy.engine import Connection, Engine, make_url

from gateway.errors import StoreError

from .schema import default_db_url, with_connection_settings

#: Key for a PostgreSQL advisory lock held while migrating (serialises concurrent upgrades).
_PG_MIGRATION_LOCK = 4586_0002


def migrations_dir() -> Path:
    """The Alembic script folder: ``$GATEWAY_MIGRATIONS`` if set, else the package's own
    ``gateway/store/migrations`` (an installed wheel), else the source tree's ``db/``."""
    override = os.environ.get("GATEWAY_MIGRATIONS")
    if override:
        candidates = [Path(override)]
    else:
        here = Path(__file__).resolve().parent
        candidates = [here / "migrations", here.parents[1] / "db"]
    for path in candidates:
        if (path / "env.py").is_file() and (path / "versions").is_dir():
            return path
    raise StoreError(
        "database migrations not found at " + " or ".join(str(p) for p in candidates),
        rule="a wheel carries them as gateway/store/migrations; reinstall the package, or set "
        "GATEWAY_MIGRATIONS to a folder holding env.py and versions/",
    )


def alembic_config(url: str, connection: Connection | None = None):  # type: ignore[no-untyped-def]
    """An Alembic :class:`~alembic.config.Config` for ``url`` without any ini file."""
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(migrations_dir()))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    if connection is not None:
        cfg.attributes["connection"] = connection
    return cfg


#: A script's ``revision = ...`` / ``down_revision = ...`` line (annotated or not).
_REV_LINE = re.compile(
    r"^(revision|down_revision)\s*(?::[^=\n]*)?=\s*"
    r"(None|\"[^\"\n]*\"|'[^'\n]*'|\([^)]*\)|\[[^\]]*\])",
    re.M,
)
#: The files Alembic reads as revision scripts (its own rule: no ``__init__``, no ``.#``).
_SCRIPT_FILE = re.compile(r"(?!\.\#|__init__)(.*\.py)$")


@functools.lru_cache(maxsize=4)
def _scripts(path: str) -> dict[str, tuple[str, ...]]:
    """Each revision of the scripts in ``path``/versions and the revisions it follows, read
    from their ``revision`` and ``down_revision`` lines (as Alembic names them) without
    importing the scripts or Alembic."""
    out: dict[str, tuple[str, ...]] = {}
    folder = Path(path) / "versions"
    for name in sorted(os.listdir(folder)):
        if not _SCRIPT_FILE.match(name) or not (folder / name).is_file():
            continue
        script = folder / name
        found: dict[str, object] = {}
        for key, value in _REV_LINE.findall(script.read_text(encoding="utf-8")):
            try:
                found.setdefault(key, ast.literal_eval(value))
            except (ValueError, SyntaxError):
                found.setdefault(key, value)  # not a literal: refused below
        rev, down = found.get("revision"), found.get("down_revision")
        downs = (down,) if isinstance(down, str) else down or ()
        if (
            not isinstance(rev, str)
            or not isinstance(downs, (tuple, list))
            or not all(isinstance(d, str) for d in downs)
        ):
            raise StoreError(
                f"migration script {script}: no revision and down_revision read from it",
                rule='a migration script has the lines revision = "NNNN_name" and '
                'down_revision = "NNNN_name" (or None, or a tuple of them)',
            )
        out[rev] = tuple(downs)
    return out


def head_revision() -> str | None:
    """The newest revision of the migration scripts: the one no other script follows (None
    when there are no scripts; read once per process)."""
    scripts = _scripts(str(migrations_dir()))
    followed = {d for downs in scripts.values() for d in downs}
    heads = [r for r in scripts if r not in followed]
    if len(heads) > 1:
        raise StoreError(
            f"the migration scripts have several heads: {', '.join(sorted(heads))}",
            rule="one line of migrations (merge the branches)",
        )
    return heads[0] if heads else None


def known_revisions() -> frozenset[str]:
    """Every revision of the migration scripts this code carries."""
    return frozenset(_scripts(str(migrations_dir())))


def check_known_revision(rev: str | None, where: str = "the database") -> None:
    """Refuse a database whose revision this code does not know: it was made (or migrated)
    by a newer release. It is never migrated down and never used."""
    if rev is None or rev in known_revisions():
        return
    from gateway import __version__

    raise StoreError(
        f"{where} is at schema revision {rev!r}, which this gateway ({__version__}, newest "
        f"revision {head_revision()!r}) does not know: it was written by a newer release; "
        "it is left untouched (never migrated down)",
        rule="install the gateway release that made it (or a newer one); a backup taken before "
        "that upgrade (`gateway db restore`) goes with this release",
        expected=head_revision(),
        got=rev,
    )


def current_revision(engine: Engine) -> str | None:
    """The revision the database is at (its ``alembic_version`` row), or None when it has
    never been migrated (no such table, or no row)."""
    with engine.connect() as conn:
        if not inspect(conn).has_table("alembic_version"):
            return None
        revs = conn.execute(text("SELECT version_num FROM alembic_version")).scalars().all()
    if len(revs) > 1:
        raise StoreError(
            f"the database's alembic_version table holds several revisions: {', '.join(revs)}",
            rule="one revision per database",
        )
    return revs[0] if revs else None


@contextlib.contextmanager
def _migration_lock(engine: Engine) -> Iterator[None]:
    """Serialise migrations of one database across processes."""
    url = engine.url
    if url.get_backend_name() == "sqlite" and url.database not in (None, "", ":memory:"):
        import fcntl

        lock_path = Path(f"{url.database}.migrate.lock")
        with open(lock_path, "a+") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)
    else:
        yield


def upgrade(engine: Engine, revision: str = "head") -> str | None:
    """Migrate the database to ``revision`` (default: the newest); returns the new revision."""
    from alembic import command
    from alembic.runtime.migration import MigrationContext

    with _migration_lock(engine), engine.begin() as conn:
        if conn.dialect.name == "postgresql":
            from sqlalchemy import text

            conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _PG_MIGRATION_LOCK})
        check_known_revision(MigrationContext.configure(conn).get_current_revision())
        command.upgrade(alembic_config(str(engine.url), conn), revision)
    return current_revision(engine)


def downgrade(engine: Engine, revision: str) -> str | None:
    from alembic import command

    with _migration_lock(engine), engine.begin() as conn:
        command.downgrade(alembic_config(str(engine.url), conn), revision)
    return current_revision(engine)


def create_db_engine(url: str | None = None) -> Engine:
    """An engine for ``url`` (default :func:`default_db_url`) without touching the schema.
    The parent folder of an SQLite file is created."""
    url = url or default_db_url()
    try:
        parsed = make_url(url)
    except Exception as exc:  # sqlalchemy.exc.ArgumentError
        raise StoreError(f"not a database URL: {url!r}", rule="database URL") from exc
    kwargs: dict[str, object] = {}
    if parsed.get_backend_name() == "sqlite":
        db = parsed.database
        if db and db != ":memory:" and not db.startswith("file:"):
            Path(db).expanduser().parent.mkdir(parents=True, exist_ok=True)
    else:
        kwargs["pool_pre_ping"] = True
    try:
        engine = create_engine(parsed, **kwargs)  # type: ignore[arg-type]
    except Exception as exc:  # missing driver and the like
        raise StoreError(f"cannot open database {url!r}: {exc}", rule="database URL") from exc
    return with_connection_settings(engine)


def open_database(url: str | None = None, *, migrate: bool | None = None) -> Engine:
    """Open the mission database at ``url`` (default: ``$GATEWAY_DB_URL`` or the SQLite file
    under ``$GATEWAY_HOME``).

    An SQLite database is created and migrated on first use. Any database that has never been
    migrated (no tables at all) is migrated too; one at an older revision is migrated when
    ``migrate`` is true and otherwise refused with a :class:`StoreError` that says to run
    ``gateway db upgrade`` (``migrate=False`` never migrates).
    """
    engine = create_db_engine(url)
    try:
        rev = current_revision(engine)
        head = head_revision()
        if rev == head:
            return engine
        check_known_revision(rev)
        sqlite = engine.url.get_backend_name() == "sqlite"
        empty = rev is None and not inspect(engine).get_table_names()
        if migrate or (migrate is None and (sqlite or empty)):
            upgrade(engine)
            return engine
    except StoreError:
        engine.dispose()
        raise
    except Exception as exc:
        engine.dispose()
        raise StoreError(
            f"cannot open database {engine.url.render_as_string(hide_password=True)}: {exc}",
            rule="database reachable and migratable",
        ) from exc
    engine.dispose()
    raise StoreError(
        f"database is at revision {rev!r}, the gateway needs {head!r}",
        rule="run `gateway db upgrade`",
        expected=head,
        got=rev,
    )
