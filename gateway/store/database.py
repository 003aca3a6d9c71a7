"""Opening the mission database and migrating it (Alembic, configured in code).

The migration scripts live in the repository's ``db/`` folder (``db/env.py``,
``db/versions/``). The Alembic configuration is built here, so ``gateway db upgrade`` works
from any working directory and no ``alembic.ini`` is needed. ``alembic`` on the command line
can still be used with ``-c`` pointing at a config whose ``script_location`` is that folder.
"""

from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import Iterator
from pathlib import Path

from sqlalchemy import create_engine, inspect
from sqlalchemy.engine import Connection, Engine, make_url

from gateway.errors import StoreError

from .base import default_db_url

#: Key for a PostgreSQL advisory lock held while migrating (serialises concurrent upgrades).
_PG_MIGRATION_LOCK = 4586_0002


def migrations_dir() -> Path:
    """The Alembic script folder (``db/`` beside the ``gateway`` package)."""
    override = os.environ.get("GATEWAY_MIGRATIONS")
    path = Path(override) if override else Path(__file__).resolve().parents[2] / "db"
    if not (path / "env.py").is_file():
        raise StoreError(
            f"database migrations not found at {path}",
            rule="the gateway must be installed from its source tree (pip install -e .) "
            "or GATEWAY_MIGRATIONS must name the db/ folder",
        )
    return path


def alembic_config(url: str, connection: Connection | None = None):  # type: ignore[no-untyped-def]
    """An Alembic :class:`~alembic.config.Config` for ``url`` without any ini file."""
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(migrations_dir()))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    if connection is not None:
        cfg.attributes["connection"] = connection
    return cfg


@functools.lru_cache(maxsize=4)
def _head(path: str) -> str | None:
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(alembic_config("sqlite://")).get_current_head()


def head_revision() -> str | None:
    """The newest revision of the migration scripts (read once per process)."""
    return _head(str(migrations_dir()))


def current_revision(engine: Engine) -> str | None:
    """The revision the database is at, or None when it has never been migrated."""
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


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

    with _migration_lock(engine), engine.begin() as conn:
        if conn.dialect.name == "postgresql":
            from sqlalchemy import text

            conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _PG_MIGRATION_LOCK})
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
        return create_engine(parsed, **kwargs)  # type: ignore[arg-type]
    except Exception as exc:  # missing driver and the like
        raise StoreError(f"cannot open database {url!r}: {exc}", rule="database URL") from exc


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
