"""Shared fixtures: where the corpora are, and the databases the tests run against."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CORPORA = Path(os.environ.get("GATEWAY_CORPORA", ROOT.parent / "shared" / "corpora"))


@pytest.fixture(scope="session")
def corpora() -> Path:
    """../shared/corpora (or $GATEWAY_CORPORA); the test is skipped when it is absent."""
    if not CORPORA.is_dir():
        pytest.skip(f"corpora folder {CORPORA} is absent")
    return CORPORA


def corpus_file(*parts: str) -> Path:
    """A file of the corpora, or skip the calling test when it is absent."""
    path = CORPORA.joinpath(*parts)
    if not path.is_file():
        pytest.skip(f"corpus file {path} is absent")
    return path


def pg_url() -> str | None:
    return os.environ.get("GATEWAY_TEST_PG_URL")


def _db_params() -> list[object]:
    params: list[object] = ["sqlite"]
    params.append(
        pytest.param(
            "postgresql",
            marks=pytest.mark.skipif(pg_url() is None, reason="GATEWAY_TEST_PG_URL is not set"),
        )
    )
    return params


@pytest.fixture(params=_db_params())
def db_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """A fresh, empty database URL: an SQLite file, and PostgreSQL when GATEWAY_TEST_PG_URL is
    set (a schema of its own per test, dropped afterwards)."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'test.db'}"
    import uuid

    from sqlalchemy import create_engine, text

    base = pg_url()
    assert base is not None
    schema = f"t_{uuid.uuid4().hex[:12]}"
    eng = create_engine(base)
    with eng.begin() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    eng.dispose()
    sep = "&" if "?" in base else "?"
    url = f"{base}{sep}options=-csearch_path%3D{schema}"

    def drop() -> None:
        eng2 = create_engine(base)
        with eng2.begin() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        eng2.dispose()

    request.addfinalizer(drop)
    return url
