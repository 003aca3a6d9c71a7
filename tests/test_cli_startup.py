"""Start-up of a command that opens the database (issue 12 §6): what it imports, not how long
it takes (a timing would depend on the machine; bench/bench_startup.py and
bench/bench_mission_files.py measure it).

`gateway plan list` imports its own verb module only, the store's plan tables in SQLAlchemy
Core without the ORM, the model package, the tasking and airspace tables or the repository,
and reads the schema revision without Alembic.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from sqlalchemy import text

from gateway.cli import VERBS, build_parser, requested_verb
from gateway.store import open_database

#: The gateway modules `gateway plan list` may import (exactly these, the model package
#: included: it reads Core rows into plain dicts).
PLAN_LIST_MODULES = {
    "gateway",
    "gateway.cli",
    "gateway.errors",
    "gateway.values",
    "gateway.commands",
    "gateway.commands._util",
    "gateway.commands._table",
    "gateway.commands.plan",
    "gateway.app",
    "gateway.app.plan_list",
    "gateway.store",
    "gateway.store.schema",
    "gateway.store.database",
    "gateway.store.plan_tables",
}
#: Third-party packages a read-only command must not load.
HEAVY = (
    "alembic",
    "mako",
    "lxml",
    "numpy",
    "shapely",
    "pyproj",
    "matplotlib",
    "pydantic",
    "fastapi",
    "tqdm",
    "nats",
    "sqlalchemy.orm",  # the listing reads Core tables (about 0.1 s of CPU to import)
)

_PROBE = """
import json, sys
from gateway.cli import main
rc = main(["--db", sys.argv[1], *sys.argv[2:]])
print(json.dumps({"rc": rc, "modules": sorted(sys.modules)}))
"""


def _run(url: str, *argv: str) -> tuple[int, set[str], str]:
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, url, *argv], capture_output=True, text=True, check=True
    )
    last = json.loads(out.stdout.strip().splitlines()[-1])
    return last["rc"], set(last["modules"]), out.stdout


@pytest.fixture
def migrated(tmp_path: Path) -> str:
    url = f"sqlite:///{tmp_path / 'g.db'}"
    open_database(url).dispose()  # created and migrated: the next open is a plain start
    return url


def test_plan_list_imports_only_what_it_uses(migrated: str) -> None:
    rc, mods, out = _run(migrated, "plan", "list", "--json")
    assert rc == 0 and "[]" in out
    gateway = {m for m in mods if m.split(".")[0] == "gateway"}
    assert gateway - PLAN_LIST_MODULES == set(), "new start-up imports"
    assert [m for m in HEAVY if m in mods] == []


def test_plan_list_reads_plans_without_the_orm(migrated: str) -> None:
    """With plans in the database (both tables read, every column type converted) the listing
    still imports no ``sqlalchemy.orm`` and prints what the workflow stored."""
    from gateway.app import plans
    from gateway.model import MissionPlan

    eng = open_database(migrated)
    a = plans.store_plan(eng, MissionPlan(plan_id="A1", name="alpha"), user="alice")
    plans.submit(eng, a.plan_id, user="alice")
    plans.approve(eng, a.plan_id, user="bob", version=1, sha256=a.content_sha256)
    b = plans.store_plan(eng, MissionPlan(plan_id="B2"), user="carol")
    with eng.connect() as conn:
        created = conn.execute(text("SELECT created_at FROM plan ORDER BY id")).scalars().all()
    eng.dispose()
    rc, mods, out = _run(migrated, "plan", "list", "--json")
    assert rc == 0
    assert "sqlalchemy.orm" not in mods and "sqlalchemy" in mods
    listed = json.loads(out[: out.rindex("\n{")])
    assert [
        (p["plan_id"], p["plan_key"], p["name"], p["created_by"], p["created_at"][:19])
        for p in listed
    ] == [
        (a.plan_id, "A1", "alpha", "alice", str(created[0])[:19].replace(" ", "T")),
        (b.plan_id, "B2", None, "carol", str(created[1])[:19].replace(" ", "T")),
    ]
    assert [(p["latest_version"], p["latest_status"], p["approved_version"]) for p in listed] == [
        (1, "approved", 1),
        (1, "draft", None),
    ]
    assert all(p["created_at"].endswith("Z") for p in listed)  # UTC-aware: UtcDateTime on Core


#: The listing commands that read SQLAlchemy Core tables without the model package (missions
#: and airspaces read Core tables too, into the model: test_tasking_listings_read_core_tables).
CORE_LISTINGS = (
    "plan list",
    "db messages",
    "db rejections",
    "users list",
    "consumers list",
    "jobs list",
    "audit list",
    "events list",
    "vehicles list",
)


#: The ORM side of the store and the workflows built on it: a command that shows one item
#: through Core imports none of them.
ORM_SIDE = {
    "gateway.store.base",
    "gateway.store.messages",
    "gateway.store.tasking",
    "gateway.store.airspaces",
    "gateway.store.plans",
    "gateway.store.service",
    "gateway.store.outbox",
    "gateway.store.repository",
    "gateway.store.lifecycle",
    "gateway.store.fastpath",
    "gateway.app.plans",
    "gateway.app.events",
}


@pytest.mark.parametrize("command", CORE_LISTINGS)
def test_core_listings_import_neither_the_orm_nor_the_model(migrated: str, command: str) -> None:
    """Each reads Core tables: no ``sqlalchemy.orm``, no model package, no ORM table module,
    no PostgreSQL dialect on SQLite, only its own verb module."""
    rc, mods, out = _run(migrated, *command.split(), "--json")
    assert rc == 0 and "[]" in out
    assert [m for m in HEAVY if m in mods] == []
    assert "sqlalchemy.dialects.postgresql" not in mods
    gateway = {m for m in mods if m.split(".")[0] == "gateway"}
    # nor the model package or the tasking queries: a listing is rows to JSON
    assert gateway & (ORM_SIDE | {"gateway.model", "gateway.store.queries"}) == set()
    verbs = {m for m in gateway if m.startswith("gateway.commands.") and m[17] != "_"}
    assert verbs == {f"gateway.commands.{command.split()[0]}"}


@pytest.mark.parametrize("verb", ["missions", "airspaces"])
def test_tasking_listings_read_core_tables(migrated: str, verb: str) -> None:
    """`missions list` and `airspaces list` read the Core tables through
    gateway.store.queries (rows converted to the model, then to JSON): no ``sqlalchemy.orm``,
    no ORM table module, no PostgreSQL dialect on SQLite, not the repository facade with the
    message lifecycle and the fast write path, only their own verb module."""
    rc, mods, out = _run(migrated, verb, "list", "--json")
    assert rc == 0 and "[]" in out
    assert "gateway.store.queries" in mods
    assert [m for m in HEAVY if m in mods] == []
    assert "sqlalchemy.dialects.postgresql" not in mods
    assert mods & ORM_SIDE == set()
    verbs = {m for m in mods if m.startswith("gateway.commands.") and m[17] != "_"}
    assert verbs == {f"gateway.commands.{verb}"}


def test_plan_show_reads_core_tables(migrated: str) -> None:
    """`plan show` reads the plan tables in Core and parses the CRD text: lxml (the CRD
    reader) is the one heavy import; `--crd` prints the stored text without it."""
    from gateway.app import plans
    from gateway.model import GeoPoint, MissionPlan, Route, Waypoint

    wp = Waypoint(number=1, position=GeoPoint(lat=50.0, lon=8.0), altitude_m=300.0)
    plan = MissionPlan(plan_id="P1", routes=[Route(route_id="R1", waypoints=[wp])])
    eng = open_database(migrated)
    plans.store_plan(eng, plan, user="alice")
    eng.dispose()
    rc, mods, out = _run(migrated, "plan", "show", "1", "--json")
    assert rc == 0 and '"plan_key": "P1"' in out
    assert [m for m in HEAVY if m in mods] == ["lxml"]
    assert "gateway.crd.reader" in mods
    assert "sqlalchemy.dialects.postgresql" not in mods
    assert mods & ORM_SIDE == set()
    rc, mods, out = _run(migrated, "plan", "show", "1", "--crd")
    assert rc == 0 and out.startswith("<?xml")
    assert [m for m in (*HEAVY, "lxml", "gateway.crd", "gateway.model") if m in mods] == []
    assert mods & ORM_SIDE == set()


def test_missions_show_reads_core_tables(migrated: str) -> None:
    """`missions show` reads on a Core connection, as `missions list` (here: no such mission,
    a clear error)."""
    rc, mods, _ = _run(migrated, "missions", "show", "NOSUCH")
    assert rc == 1
    assert "gateway.store.queries" in mods
    assert [m for m in HEAVY if m in mods] == []
    assert mods & ORM_SIDE == set()


@pytest.mark.parametrize("action", ["verify", "anchor"])
def test_audit_verify_and_anchor_read_core_tables(migrated: str, action: str) -> None:
    """`audit verify` / `audit anchor` read the chain, the head and the seals in Core
    (gateway.app.audit_chain), not the appending side with the ORM."""
    rc, mods, out = _run(migrated, "audit", action, "--json")
    assert rc == 0
    assert ('"seq": 0' if action == "anchor" else '"ok": true') in out
    assert "gateway.app.audit_chain" in mods and "gateway.app.audit" not in mods
    assert [m for m in HEAVY if m in mods] == []
    assert "sqlalchemy.dialects.postgresql" not in mods
    assert mods & ORM_SIDE == set()


def test_doctor_reads_the_database_without_the_orm(migrated: str) -> None:
    """`doctor` checks the schema revision and the audit chain in Core: no ORM, no Alembic;
    the optional drivers it reports on (psycopg, nats-py) it imports on purpose."""
    _rc, mods, out = _run(migrated, "doctor", "--json")  # rc: the warnings of a test home
    checks = {c["name"]: c["status"] for c in json.loads(out[: out.rindex("\n{")])["checks"]}
    assert (checks["schema"], checks["audit"]) == ("ok", "ok")
    assert [m for m in HEAVY if m in mods and m != "nats"] == []
    assert mods & ORM_SIDE == set()
    assert "gateway.app.audit_chain" in mods


def test_db_current_reads_the_revision_without_alembic(migrated: str) -> None:
    """`db current` selects the alembic_version row and reads the scripts' revision lines:
    no Alembic, no Mako, no ORM, at head or not."""
    from gateway.store.database import create_db_engine, downgrade, head_revision

    rc, mods, out = _run(migrated, "db", "current", "--json")
    assert rc == 0
    got = json.loads(out[: out.rindex("\n{")])
    assert (got["current"], got["head"], got["up_to_date"]) == (head_revision(),) * 2 + (True,)
    assert [m for m in HEAVY if m in mods] == []
    assert "sqlalchemy.dialects.postgresql" not in mods
    eng = create_db_engine(migrated)
    downgrade(eng, "0008_plan_import")
    eng.dispose()
    rc, mods, out = _run(migrated, "db", "current")
    assert rc == 0 and "revision 0008_plan_import, newest" in out and "gateway db upgrade" in out
    assert [m for m in HEAVY if m in mods] == []


def test_open_at_head_does_not_import_alembic(migrated: str) -> None:
    code = (
        "import sys\nfrom gateway.store import open_database\n"
        f"open_database({migrated!r}).dispose()\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('alembic', 'mako')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_database_not_at_head_still_takes_the_alembic_path(tmp_path: Path) -> None:
    """Read without Alembic, "at head" is said only for the head: an older database is still
    migrated (SQLite) and a newer one still refused."""
    from gateway.errors import StoreError
    from gateway.store.database import current_revision, downgrade, head_revision

    url = f"sqlite:///{tmp_path / 'old.db'}"
    eng = open_database(url)
    downgrade(eng, "0008_plan_import")
    eng.dispose()
    eng = open_database(url)  # migrated back up on open
    assert current_revision(eng) == head_revision()
    with eng.begin() as c:
        c.execute(text("UPDATE alembic_version SET version_num = '9999_future'"))
    eng.dispose()
    with pytest.raises(StoreError, match="does not know"):
        open_database(url)


def test_requested_verb_reads_only_a_plain_line() -> None:
    assert requested_verb(["plan", "list"]) == "plan"
    assert requested_verb(["--db", "sqlite://", "plan", "list"]) == "plan"
    assert requested_verb(["--db=sqlite://", "vsm-sim"]) == "vsm-sim"
    assert requested_verb(["--help"]) is None
    assert requested_verb(["--version"]) is None
    assert requested_verb(["--d", "x", "plan"]) is None  # abbreviation: the full parser reads it
    assert requested_verb(["nosuchverb"]) is None
    assert requested_verb([]) is None


def test_one_verb_parser_is_the_full_parser_of_that_verb() -> None:
    """The parser built for one verb parses its lines as the full parser does."""
    line = ["--db", "sqlite://", "plan", "check", "3", "--buffer-m", "20", "--json"]
    one = vars(build_parser("plan").parse_args(line))
    full = vars(build_parser().parse_args(line))
    assert one.keys() == full.keys()
    assert {k: v for k, v in one.items() if k != "func"} == {
        k: v for k, v in full.items() if k != "func"
    }
    assert one["func"].__qualname__ == full["func"].__qualname__
    assert set(VERBS) >= {"plan", "db", "missions", "vsm-sim"}


def test_plan_import_limits_named_without_the_crd_package() -> None:
    from gateway.commands import plan
    from gateway.crd import DEFAULT_LIMITS

    assert (
        DEFAULT_LIMITS.max_bytes,
        DEFAULT_LIMITS.max_depth,
    ) == (plan.CRD_MAX_BYTES, plan.CRD_MAX_DEPTH)
