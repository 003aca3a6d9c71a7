"""Alembic migrations: they produce exactly the ORM metadata, on SQLite and PostgreSQL; the
SQLite default is created and migrated on first use; `gateway db upgrade` works from any cwd."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from gateway.cli import main
from gateway.errors import StoreError
from gateway.store import metadata, open_database
from gateway.store.database import (
    create_db_engine,
    current_revision,
    downgrade,
    head_revision,
    migrations_dir,
    upgrade,
)

TASKING_TABLES = {
    "message",
    "message_rejection",
    "message_reference",
    "raw_set",
    "tasking_unit",
    "mission",
    "mission_aircraft",
    "mission_location",
    "mission_target",
    "mission_route_point",
    "airspace",
    "airspace_period",
    "airspace_control_point",
}


def test_migrations_match_the_orm_metadata(db_url: str) -> None:
    engine = create_db_engine(db_url)
    try:
        assert current_revision(engine) is None
        assert upgrade(engine) == head_revision()
        with engine.connect() as conn:
            ctx = MigrationContext.configure(conn, opts={"compare_type": True})
            diff = compare_metadata(ctx, metadata())
        assert diff == []
        assert set(inspect(engine).get_table_names()) >= TASKING_TABLES
    finally:
        engine.dispose()


def test_downgrade_to_nothing_and_back(db_url: str) -> None:
    engine = create_db_engine(db_url)
    try:
        upgrade(engine)
        assert downgrade(engine, "base") is None
        left = set(inspect(engine).get_table_names()) - {"alembic_version"}
        assert left == set()
        assert upgrade(engine, "0001_tasking") == "0001_tasking"
        assert set(inspect(engine).get_table_names()) >= TASKING_TABLES
    finally:
        engine.dispose()


def test_sqlite_default_is_created_and_migrated_on_first_use(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    home = tmp_path / "deep" / "home"
    monkeypatch.setenv("GATEWAY_HOME", str(home))
    monkeypatch.delenv("GATEWAY_DB_URL", raising=False)
    engine = open_database()
    try:
        assert (home / "gateway.db").is_file()
        assert current_revision(engine) == head_revision()
    finally:
        engine.dispose()
    # a second open is a no-op
    engine = open_database()
    assert current_revision(engine) == head_revision()
    engine.dispose()


def test_an_old_revision_is_refused_unless_migrating(db_url: str) -> None:
    engine = create_db_engine(db_url)
    upgrade(engine, "0001_tasking")
    engine.dispose()
    if head_revision() == "0001_tasking":
        pytest.skip("only one revision")
    with pytest.raises(StoreError) as exc:
        open_database(db_url, migrate=False)
    assert "gateway db upgrade" in str(exc.value)
    engine = open_database(db_url, migrate=True)
    assert current_revision(engine) == head_revision()
    engine.dispose()


def test_cli_db_upgrade_from_another_cwd(
    db_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["--db", db_url, "db", "upgrade", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["from"] is None and out["to"] == head_revision()
    assert main(["--db", db_url, "db", "current", "--json"]) == 0
    cur = json.loads(capsys.readouterr().out)
    assert cur["up_to_date"] is True and cur["current"] == head_revision()
    # again: nothing to do, still success
    assert main(["--db", db_url, "db", "upgrade"]) == 0
    assert head_revision() in capsys.readouterr().out


def test_bad_url_is_a_store_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--db", "nonsense://", "db", "upgrade"]) == 1
    assert "error:" in capsys.readouterr().err


def test_migrations_dir_is_in_the_source_tree() -> None:
    d = migrations_dir()
    assert (d / "env.py").is_file()
    assert (d / "versions" / "0001_tasking.py").is_file()


def _open_worker(url: str, barrier, out) -> None:  # type: ignore[no-untyped-def]
    try:
        barrier.wait(timeout=60)
        eng = open_database(url)
        out.put(current_revision(eng))
        eng.dispose()
    except Exception as exc:  # reported to the parent, which fails the test
        out.put(f"error: {exc!r}")


def test_concurrent_first_open_migrates_once(db_url: str) -> None:
    """Several processes opening a brand-new database at the same moment all succeed."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    barrier, out = ctx.Barrier(3), ctx.Queue()
    procs = [ctx.Process(target=_open_worker, args=(db_url, barrier, out)) for _ in range(3)]
    for p in procs:
        p.start()
    got = [out.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(timeout=60)
    assert got == [head_revision()] * 3


def test_the_scripts_read_without_alembic_are_alembics() -> None:
    """head_revision / known_revisions read the scripts' revision lines (no Alembic import):
    the same head, revisions and predecessors as Alembic's script directory."""
    from alembic.script import ScriptDirectory

    from gateway.store.database import _scripts, alembic_config, known_revisions

    sd = ScriptDirectory.from_config(alembic_config("sqlite://"))
    assert head_revision() == sd.get_current_head()
    assert known_revisions() == {r.revision for r in sd.walk_revisions()}
    assert _scripts(str(migrations_dir())) == {
        r.revision: tuple(r._all_down_revisions) for r in sd.walk_revisions()
    }


def _scripts_dir(tmp_path: Path, scripts: dict[str, str]) -> Path:
    (tmp_path / "versions").mkdir(parents=True)
    (tmp_path / "env.py").write_text("")
    for name, body in scripts.items():
        (tmp_path / "versions" / name).write_text(body)
    return tmp_path


def test_the_head_of_a_branched_or_broken_folder_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from gateway.store import database

    ok = {
        "0001_a.py": 'revision: str = "0001_a"\ndown_revision: str | None = None\n',
        "0002_b.py": "revision = '0002_b'\ndown_revision = '0001_a'\n",
        "0003_m.py": 'revision = "0003_m"\ndown_revision = ("0002_b",)\n',
        "__init__.py": "",  # not a script (Alembic's rule)
    }
    monkeypatch.setenv("GATEWAY_MIGRATIONS", str(_scripts_dir(tmp_path / "ok", ok)))
    assert database.head_revision() == "0003_m"
    assert database.known_revisions() == {"0001_a", "0002_b", "0003_m"}
    branched = ok | {"0003_c.py": 'revision = "0003_c"\ndown_revision = "0002_b"\n'}
    monkeypatch.setenv("GATEWAY_MIGRATIONS", str(_scripts_dir(tmp_path / "br", branched)))
    with pytest.raises(StoreError, match="several heads: 0003_c, 0003_m"):
        database.head_revision()
    broken = ok | {"0004_x.py": "revision = make_one()\ndown_revision = '0003_m'\n"}
    monkeypatch.setenv("GATEWAY_MIGRATIONS", str(_scripts_dir(tmp_path / "bad", broken)))
    with pytest.raises(StoreError, match=r"0004_x\.py: no revision"):
        database.head_revision()


def test_current_revision_reads_the_version_table(tmp_path: Path) -> None:
    """No table or no row: None; one row: it; several: a clear error (not Alembic's)."""
    from sqlalchemy import text

    eng = create_db_engine(f"sqlite:///{tmp_path / 'v.db'}")
    assert current_revision(eng) is None
    with eng.begin() as c:
        c.execute(text("CREATE TABLE alembic_version (version_num VARCHAR(32) NOT NULL)"))
    assert current_revision(eng) is None
    with eng.begin() as c:
        c.execute(text("INSERT INTO alembic_version VALUES ('0002_plans')"))
    assert current_revision(eng) == "0002_plans"
    with eng.begin() as c:
        c.execute(text("INSERT INTO alembic_version VALUES ('0003_service')"))
    with pytest.raises(StoreError, match="several revisions: 0002_plans, 0003_service"):
        current_revision(eng)
    eng.dispose()
