"""The listing commands that read the database without the ORM (issue 12 §6): their ``--json``
output on a populated database, and what they import.

The database is filled by the project's own workflows (ingest of the corpus ATO and ACO, a
plan import, users, consumers, vehicle links, jobs; audit records and events follow from them).
Each command's output is compared with the listing as the store's ORM classes give it (the
formulation these commands had before they read Core tables): a change of a value, a key, an
order or a filter shows. Each command runs in a subprocess that then reports whether
``sqlalchemy.orm`` was imported.
"""

from __future__ import annotations

import json
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest
from conftest import corpus_file
from sqlalchemy import select

from gateway.cli import main
from gateway.store import open_database
from gateway.values import to_jsonable

FIX = Path(__file__).parent / "crd" / "fixtures"

_PROBE = """
import json, sys
from gateway.cli import main
rc = main(sys.argv[1:])
sys.stdout.flush()
print(json.dumps({"rc": rc, "orm": "sqlalchemy.orm" in sys.modules}), file=sys.stderr)
"""


def _cli(url: str, *argv: str) -> tuple[Any, bool]:
    """``gateway --db URL ARGV --json`` in a subprocess: its JSON output, and whether it
    imported ``sqlalchemy.orm``."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, "--db", url, *argv, "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    status = json.loads(out.stderr.strip().splitlines()[-1])
    assert status["rc"] == 0, out.stderr
    return json.loads(out.stdout), status["orm"]


def _plain(obj: Any) -> Any:
    """``obj`` as ``print_json`` writes it, read back."""
    return json.loads(json.dumps(to_jsonable(obj), ensure_ascii=False))


@pytest.fixture(scope="module")
def populated(tmp_path_factory: pytest.TempPathFactory) -> str:
    pytest.importorskip("gateway.adatp3.decode")
    tmp = tmp_path_factory.mktemp("listings")
    url = f"sqlite:///{tmp / 'g.db'}"
    aco = corpus_file("adatp3", "esri_monterey_strike_aco.txt")
    ato = corpus_file("adatp3", "esri_monterey_strike_ato.txt")
    mp = pytest.MonkeyPatch()
    mp.setenv("GATEWAY_APPROVAL_KEY_FILE", str(tmp / "approval.key"))
    mp.setenv("GATEWAY_HOME", str(tmp))
    try:
        db = ["--db", url]
        assert main([*db, "ingest", str(aco), str(ato)]) == 0
        broken = tmp / "broken.txt"  # a rejection, with its errors
        broken.write_text(
            "MSGID/ATO/CAOC7/13/AUG/INI//\nAMSNDAT/N/UAV201/-/-/-/-/ISR/-/-/-/DEPLOC:ETNS/029900ZAUG//\n"
        )
        main([*db, "ingest", str(broken)])
        garbage = tmp / "garbage.txt"
        garbage.write_text("not a message at all\n")
        main([*db, "ingest", str(garbage)])
        assert main([*db, "plan", "import", str(FIX / "arducopter.waypoints")]) == 0
        # a plan with an approval trail: v1 submitted and approved (sealed), v2 its revision
        assert main([*db, "plan", "import", str(FIX / "qgc_v1.plan"), "--accept-loss"]) == 0
        assert main([*db, "plan", "submit", "2", "--user", "alice"]) == 0
        assert main([*db, "plan", "approve", "2", "--version", "1", "--user", "bob"]) == 0
        assert main([*db, "plan", "revise", "2", "--user", "carol"]) == 0
        assert main([*db, "users", "add", "alice", "--role", "planner", "--by", "root"]) == 0
        assert main([*db, "users", "add", "bob", "--role", "admin", "--by", "root"]) == 0
        assert main([*db, "users", "token", "alice", "--by", "root"]) == 0
        assert main([*db, "users", "revoke", "bob", "--by", "root"]) == 0
        for name, level, rel, eps in (
            ("c2", "SECRET", "GBR,USA", ["udp://10.0.0.1:5000", "udp://10.0.0.2:5001"]),
            ("viewer", "UNCLASSIFIED", "", []),
        ):
            args = ["consumers", "add", name, "--clearance", level, "--rel", rel, "--by", "root"]
            assert main([*db, *args, *(x for e in eps for x in ("--endpoint", e))]) == 0
        assert main([*db, "vehicles", "add", "uav-2", "--vsm", "udp://10.1.0.2:4586"]) == 0
        assert (
            main([*db, "vehicles", "add", "uav-1", "--vsm", "udp://10.1.0.1:4586", "--vsm-id", "7"])
            == 0
        )
        assert main([*db, "vehicles", "remove", "uav-2", "--by", "root"]) == 0
        _jobs(url)
    finally:
        mp.undo()
    return url


def _jobs(url: str) -> None:
    """Three jobs: queued, running, failed with an error holding a server path."""
    from sqlalchemy import update

    from gateway.app import jobs
    from gateway.store.service_tables import job_table

    eng = open_database(url)
    ids = [jobs.create_job(eng, "sleep", {"seconds": i}, owner="alice") for i in (1, 2, 3)]
    with eng.begin() as c:
        c.execute(
            update(job_table)
            .where(job_table.c.id == ids[1])
            .values(state="running", progress=0.5, started_at=datetime.now(UTC))
        )
        c.execute(
            update(job_table)
            .where(job_table.c.id == ids[2])
            .values(
                state="failed",
                error={"error": "StoreError", "message": "no /srv/gw/jobs/3/in.csv", "trace": "x"},
                finished_at=datetime.now(UTC),
            )
        )
    eng.dispose()


# --------------------------------------------------------------------------- the ORM listings


def _orm(url: str, read: Any) -> Any:
    from gateway.store.base import StoreSession

    eng = open_database(url)
    try:
        with StoreSession(eng) as s:
            return _plain(read(s))
    finally:
        eng.dispose()


def _orm_users(s: Any) -> list[dict[str, Any]]:
    from gateway.store.service import TokenRow, UserRow

    out = []
    for u in s.scalars(select(UserRow).order_by(UserRow.id)):
        tokens = s.scalars(select(TokenRow).where(TokenRow.user_id == u.id)).all()
        out.append(
            {
                "name": u.name,
                "role": u.role,
                "active": u.active,
                "created_at": u.created_at,
                "created_by": u.created_by,
                "tokens": len([t for t in tokens if t.revoked_at is None]),
                "revoked_tokens": len([t for t in tokens if t.revoked_at is not None]),
            }
        )
    return out


def _orm_consumers(s: Any) -> list[dict[str, Any]]:
    from gateway.store.service import ConsumerEndpointRow, ConsumerRow

    out = []
    for c in s.scalars(select(ConsumerRow).order_by(ConsumerRow.id)):
        urls = list(
            s.scalars(
                select(ConsumerEndpointRow.url)
                .where(ConsumerEndpointRow.consumer_id == c.id)
                .order_by(ConsumerEndpointRow.id)
            )
        )
        out.append(
            {
                "name": c.name,
                "clearance": c.clearance,
                "releasability": list(c.releasability or []),
                "endpoints": urls,
                "endpoint": urls[0] if urls else None,
                "created_at": c.created_at,
            }
        )
    return out


def _orm_jobs(s: Any) -> list[dict[str, Any]]:
    from gateway.store.service import JobRow

    rows = s.scalars(select(JobRow).order_by(JobRow.id.desc()).limit(100))
    return [
        {
            "id": r.id,
            "kind": r.kind,
            "state": r.state,
            "progress": r.progress,
            "message": r.message,
            "params": r.params,
            "result": r.result,
            "error": None
            if r.error is None
            else {"error": r.error["error"], "message": "no in.csv", "code": "store-error"},
            "cancel_requested": r.cancel_requested,
            "owner": r.owner,
            "instance": r.instance,
            "exclusive_key": r.exclusive_key,
            "created_at": r.created_at,
            "started_at": r.started_at,
            "finished_at": r.finished_at,
        }
        for r in rows
    ]


def _orm_audit(s: Any) -> list[dict[str, Any]]:
    from gateway.store.service import AuditRow

    return [
        {
            "seq": r.seq,
            "at": r.at,
            "actor": r.actor,
            "action": r.action,
            "target": r.target,
            "outcome": r.outcome,
            "details": r.details,
            "prev_hash": r.prev_hash,
            "hash": r.hash,
        }
        for r in s.scalars(select(AuditRow).order_by(AuditRow.seq).limit(100))
    ]


def _orm_vehicles(s: Any) -> list[dict[str, Any]]:
    from gateway.store.service import VehicleLinkRow

    def hexa(n: int | None) -> str | None:
        return None if n is None else f"0x{n:08X}"

    return [
        {
            "name": r.name,
            "vsm": r.vsm,
            "vsm_id": r.vsm_id,
            "vsm_id_hex": hexa(r.vsm_id),
            "cucs_id": r.cucs_id,
            "cucs_id_hex": hexa(r.cucs_id),
            "description": r.description,
            "enabled": r.enabled,
            "created_at": r.created_at,
            "created_by": r.created_by,
            "disabled_at": r.disabled_at,
            "disabled_by": r.disabled_by,
        }
        for r in s.scalars(select(VehicleLinkRow).order_by(VehicleLinkRow.name))
    ]


def _orm_events(s: Any) -> list[dict[str, Any]]:
    from gateway.store.outbox import OutboxRow

    rows = s.scalars(select(OutboxRow).order_by(OutboxRow.seq).limit(100))
    return [{"seq": r.seq, "published": r.published_at is not None, "event": r.event} for r in rows]


def _orm_plans(s: Any) -> list[dict[str, Any]]:
    from gateway.store.plans import PlanRow

    out = []
    for p in s.scalars(select(PlanRow).order_by(PlanRow.id)):
        vs = list(p.versions)
        approved = [v.version for v in vs if v.status == "approved"]
        out.append(
            {
                "plan_id": p.id,
                "plan_key": p.plan_key,
                "name": p.name,
                "mission_number": p.mission_number,
                "created_at": p.created_at,
                "created_by": p.created_by,
                "latest_version": vs[-1].version if vs else None,
                "latest_status": vs[-1].status if vs else None,
                "approved_version": approved[-1] if approved else None,
            }
        )
    return out


def _orm_messages(s: Any) -> list[dict[str, Any]]:
    from sqlalchemy import func

    from gateway.store.airspaces import AirspaceRow
    from gateway.store.convert import header_from_row
    from gateway.store.messages import MessageRow
    from gateway.store.tasking import MissionRow

    out = []
    for r in s.scalars(select(MessageRow).order_by(MessageRow.id)):
        h = header_from_row(r)
        n_m = s.scalar(
            select(func.count()).select_from(MissionRow).where(MissionRow.message_id == r.id)
        )
        n_a = s.scalar(
            select(func.count()).select_from(AirspaceRow).where(AirspaceRow.message_id == r.id)
        )
        out.append(
            {
                "message_id": r.id,
                "identifier": h.identifier,
                "originator": h.originator,
                "serial": h.serial,
                "qualifier": h.qualifier.value if h.qualifier else None,
                "qualifier_serial": h.qualifier_serial,
                "status": r.status,
                "kind": r.kind,
                "missions": n_m,
                "airspaces": n_a,
                "supersedes_id": r.supersedes_id,
                "superseded_by_id": r.superseded_by_id,
                "corrects_id": r.corrects_id,
                "references": [x.referenced_message_id for x in r.references],
                "source": r.source,
                "line": r.start_line,
                "received_at": r.received_at,
                "sha256": r.sha256,
                "warnings": list(r.warnings or []),
            }
        )
    return out


def _orm_rejections(s: Any) -> list[dict[str, Any]]:
    from gateway.store.messages import RejectionRow

    return [
        {
            "rejection_id": r.id,
            "received_at": r.received_at,
            "source": r.source,
            "line": r.start_line,
            "identifier": r.identifier,
            "size_bytes": r.size_bytes,
            "truncated": r.truncated,
            "sha256": r.sha256,
            "errors": r.errors,
        }
        for r in s.scalars(select(RejectionRow).order_by(RejectionRow.id))
    ]


class _Cols:
    """An ORM row's columns as a Core row gives them (attributes and ``_mapping``)."""

    def __init__(self, obj: Any) -> None:
        self._mapping = {c.key: getattr(obj, c.key) for c in obj.__table__.columns}
        self.__dict__.update(self._mapping)


def _orm_mission_records(s: Any, *, raw_sets: bool = False) -> list[Any]:
    """Every mission (any status) from the ORM classes and their relationships, converted."""
    from gateway.store.convert import mission_from_row
    from gateway.store.messages import MessageRow
    from gateway.store.queries import MissionRecord
    from gateway.store.tasking import MissionRow

    stmt = (
        select(MissionRow, MessageRow.status)
        .join(MessageRow, MessageRow.id == MissionRow.message_id)
        .order_by(MissionRow.message_id, MissionRow.seq)
    )
    return [
        MissionRecord(
            message_id=m.message_id,
            mission_id=m.id,
            status=status,
            mission=mission_from_row(
                m,
                unit=m.unit_row,
                aircraft=[_Cols(a) for a in m.aircraft],
                locations=m.locations,
                targets=m.targets,
                route=m.route,
                raw_sets=m.raw_sets if raw_sets else (),
            ),
        )
        for m, status in s.execute(stmt).all()
    ]


def _orm_airspace_records(s: Any) -> list[Any]:
    """Every airspace (any status) from the ORM classes and their relationships, converted."""
    from gateway.store.airspaces import AirspaceRow
    from gateway.store.convert import airspace_from_row
    from gateway.store.messages import MessageRow
    from gateway.store.queries import AirspaceRecord

    stmt = (
        select(AirspaceRow, MessageRow.status, MessageRow.period_start, MessageRow.period_end)
        .join(MessageRow, MessageRow.id == AirspaceRow.message_id)
        .order_by(AirspaceRow.message_id, AirspaceRow.seq)
    )
    out = []
    for a, status, start, end in s.execute(stmt).all():
        rec = AirspaceRecord(
            message_id=a.message_id,
            airspace_id=a.id,
            status=status,
            airspace=airspace_from_row(a, periods=a.periods, control_points=a.control_points),
        )
        out.append((rec, start, end))
    return out


_IN_FORCE = ("stored", "amended")


def _orm_missions(
    s: Any, *, message: int | None = None, mission: str | None = None, all: bool = False
) -> list[dict[str, Any]]:
    from gateway.store.views import mission_json

    return [
        mission_json(r, raw_sets=False)
        for r in _orm_mission_records(s)
        if (all or r.status in _IN_FORCE)
        and (message is None or r.message_id == message)
        and (mission is None or r.mission.mission_number == mission)
    ]


def _active(rec: Any, start: datetime | None, end: datetime | None, t: datetime) -> bool:
    periods = rec.airspace.periods
    if periods:
        return any(p.start <= t and (p.end is None or p.end >= t) for p in periods)
    return (start is None or start <= t) and (end is None or end >= t)


def _orm_airspaces(
    s: Any,
    *,
    message: int | None = None,
    usage: str | None = None,
    all: bool = False,
    active_at: datetime | None = None,
) -> list[dict[str, Any]]:
    from gateway.store.views import airspace_json

    return [
        airspace_json(r)
        for r, start, end in _orm_airspace_records(s)
        if (all or r.status in _IN_FORCE)
        and (message is None or r.message_id == message)
        and (usage is None or r.airspace.admits(usage))
        and (active_at is None or _active(r, start, end, active_at))
    ]


ORM_LISTINGS = {
    "db messages": _orm_messages,
    "db rejections": _orm_rejections,
    "plan list": _orm_plans,
    "users list": _orm_users,
    "consumers list": _orm_consumers,
    "jobs list": _orm_jobs,
    "audit list": _orm_audit,
    "vehicles list": _orm_vehicles,
    "events list": _orm_events,
    "missions list": _orm_missions,
    "airspaces list": _orm_airspaces,
}


@pytest.mark.parametrize("command", sorted(ORM_LISTINGS))
def test_listing_json_is_the_orm_listing_and_imports_no_orm(populated: str, command: str) -> None:
    listed, orm = _cli(populated, *command.split())
    assert listed == _orm(populated, ORM_LISTINGS[command])
    assert len(listed) >= (1 if command == "plan list" else 2)  # what the listing shows
    assert orm is False, f"`gateway {command}` imported sqlalchemy.orm"


def test_the_populated_listings_hold_every_case(populated: str) -> None:
    """The fixture covers what the listings convert: revoked and live tokens, several
    endpoints and none, a disabled link and a DLI ID, a failed job's scrubbed error,
    audit records and events of ingest and plans."""
    users, _ = _cli(populated, "users", "list")
    assert [(u["name"], u["tokens"], u["revoked_tokens"], u["active"]) for u in users] == [
        ("alice", 2, 0, True),
        ("bob", 0, 1, False),
    ]
    consumers, _ = _cli(populated, "consumers", "list")
    assert [len(c["endpoints"]) for c in consumers] == [2, 0]
    links, _ = _cli(populated, "vehicles", "list")
    assert [(v["name"], v["enabled"], v["vsm_id_hex"]) for v in links] == [
        ("uav-1", True, "0x00000007"),
        ("uav-2", False, None),
    ]
    enabled, _ = _cli(populated, "vehicles", "list", "--enabled")
    assert [v["name"] for v in enabled] == ["uav-1"]
    jobs, _ = _cli(populated, "jobs", "list")
    assert [j["state"] for j in jobs] == ["failed", "running", "queued"]
    assert jobs[0]["error"]["message"] == "no in.csv" and "trace" not in jobs[0]["error"]
    failed, _ = _cli(populated, "jobs", "list", "--state", "failed")
    assert [j["id"] for j in failed] == [jobs[0]["id"]]
    audit, _ = _cli(populated, "audit", "list", "--action", "vehicle.*")
    assert [r["action"] for r in audit] == ["vehicle.added", "vehicle.added", "vehicle.disabled"]
    messages, _ = _cli(populated, "db", "messages")
    assert [
        (m["identifier"], m["qualifier"], m["missions"] > 0 or m["airspaces"] > 0) for m in messages
    ] == [
        ("ACO", "INI", True),
        ("ATO", "INI", True),
    ]
    assert messages[1]["references"] and messages[0]["warnings"]
    atos, _ = _cli(populated, "db", "messages", "--identifier", "ato")
    assert [m["message_id"] for m in atos] == [messages[1]["message_id"]]
    rejections, _ = _cli(populated, "db", "rejections")
    assert len(rejections) == 2 and all(r["errors"] for r in rejections)
    events, _ = _cli(populated, "events", "list", "--type", "message.stored")
    assert len(events) == 2 and all(e["event"]["type"] == "gateway.message.stored" for e in events)
    assert all(e["published"] is False for e in events)


_T = datetime(2016, 7, 28, 10, 0, tzinfo=UTC)

#: (command line, ORM listing with the same filters, how many it must show at least)
TASKING_FILTERS = [
    (["missions", "list", "--all"], lambda s: _orm_missions(s, all=True), 10),
    (["missions", "list", "--message", "2"], lambda s: _orm_missions(s, message=2), 10),
    (["missions", "list", "--message", "1"], lambda s: _orm_missions(s, message=1), 0),
    (
        ["missions", "list", "--mission", "Mission 03"],
        lambda s: _orm_missions(s, mission="Mission 03"),
        1,
    ),
    (["airspaces", "list", "--all"], lambda s: _orm_airspaces(s, all=True), 10),
    (["airspaces", "list", "--message", "1"], lambda s: _orm_airspaces(s, message=1), 10),
    (["airspaces", "list", "--usage", "UAV"], lambda s: _orm_airspaces(s, usage="UAV"), 1),
    (
        ["airspaces", "list", "--active-at", "2016-07-28T10:00Z"],
        lambda s: _orm_airspaces(s, active_at=_T),
        1,
    ),
    (
        ["airspaces", "list", "--active-at", "2016-07-28T10:00", "--usage", "UAV", "--all"],
        lambda s: _orm_airspaces(s, active_at=_T, usage="UAV", all=True),
        0,
    ),
]


@pytest.mark.parametrize(("argv", "read", "least"), TASKING_FILTERS, ids=lambda x: str(x))
def test_tasking_listing_filters_are_the_orm_listing(
    populated: str, argv: list[str], read: Any, least: int
) -> None:
    listed, orm = _cli(populated, *argv)
    expected = _orm(populated, read)
    assert listed == expected
    assert len(listed) >= least
    assert orm is False


def test_tasking_listings_text_output_is_the_json_shown(populated: str) -> None:
    """The table lines: one per listed object, after the header, with its message id and
    name/mission number first."""
    import contextlib
    import io

    for verb, key in (("missions", "mission_number"), ("airspaces", "name")):
        listed, _ = _cli(populated, verb, "list")
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            assert main(["--db", populated, verb, "list"]) == 0
        lines = buf.getvalue().splitlines()
        assert len(lines) == 1 + len(listed)
        for line, item in zip(lines[1:], listed, strict=True):
            assert line.startswith(str(item["message_id"]))
            assert str(item[key]) in line


# --------------------------------------------------------------------------- one item shown


def _copy(url: str, path: Path) -> str:
    """A copy of the SQLite database at ``url`` (its WAL included), as a URL."""
    import sqlite3

    src, dst = sqlite3.connect(url.removeprefix("sqlite:///")), sqlite3.connect(path)
    with dst:
        src.backup(dst)
    src.close()
    dst.close()
    return f"sqlite:///{path}"


def _orm_plan_show(s: Any, plan_id: int, version: int | None = None) -> dict[str, Any]:
    """What ``plan show --json`` printed when it read the ORM classes: the plan, its versions
    through the relationship, the version loaded (hash checked) and parsed."""
    from gateway.app.plans import load_version
    from gateway.store import plans as store
    from gateway.store.plan_tables import plan_summary

    row = store.require_plan(s, plan_id)
    vs = list(row.versions)
    d = plan_summary(row, vs)
    d["versions"] = [store.version_summary(v) for v in vs]
    v, plan = load_version(s, plan_id, version)
    d["shown_version"] = v.version
    d["plan"] = to_jsonable(plan)
    return d


@pytest.mark.parametrize(("plan_id", "version"), [(1, None), (2, None), (2, 1), (2, 2)])
def test_plan_show_is_the_orm_show_and_imports_no_orm(
    populated: str, plan_id: int, version: int | None
) -> None:
    argv = ["plan", "show", str(plan_id)] + ([] if version is None else ["--version", str(version)])
    shown, orm = _cli(populated, *argv)
    assert shown == _orm(populated, lambda s: _orm_plan_show(s, plan_id, version))
    assert orm is False
    assert shown["shown_version"] == (version or len(shown["versions"]))
    assert shown["plan"]["routes"], "a plan with its waypoints"


def test_plan_show_holds_the_approval_trail(populated: str) -> None:
    shown, _ = _cli(populated, "plan", "show", "2")
    assert [(v["status"], v["sealed"], v["approved_by"]) for v in shown["versions"]] == [
        ("approved", True, "bob"),
        ("draft", False, None),
    ]
    assert (
        shown["versions"][1]["authors"] == ["carol"] or "carol" in shown["versions"][1]["authors"]
    )


def test_plan_show_crd_is_the_stored_text(populated: str) -> None:
    from gateway.store.plans import PlanVersionRow

    def stored(s: Any) -> str:
        return s.scalars(
            select(PlanVersionRow.content).where(
                PlanVersionRow.plan_id == 2, PlanVersionRow.version == 1
            )
        ).one()

    argv = ["--db", populated, "plan", "show", "2", "--crd", "--version", "1"]
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, *argv],
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout == _orm(populated, stored)
    assert json.loads(out.stderr.strip().splitlines()[-1]) == {"rc": 0, "orm": False}


@pytest.mark.parametrize(
    ("argv", "error"),
    [
        (["plan", "show", "99"], "no plan 99"),
        (["plan", "show", "2", "--version", "9"], "plan 2 has no version 9"),
        (["plan", "show", "99", "--crd"], "no plan 99"),
    ],
)
def test_plan_show_of_what_is_not_there_is_a_clear_error(
    populated: str, argv: list[str], error: str
) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "gateway.cli", "--db", populated, *argv],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 1 and out.stdout == ""
    assert error in out.stderr and "Traceback" not in out.stderr


def test_plan_show_refuses_a_changed_submitted_version(populated: str, tmp_path: Path) -> None:
    """A version that is not a draft has its hash checked before it is shown."""
    from sqlalchemy import create_engine, text

    db = tmp_path / "changed.db"
    eng = create_engine(_copy(populated, db))
    with eng.begin() as c:
        c.execute(text("UPDATE plan_version SET content = content || ' ' WHERE plan_id = 2"))
    eng.dispose()
    argv = ["--db", f"sqlite:///{db}", "plan", "show", "2", "--version", "1"]
    bad = subprocess.run(
        [sys.executable, "-m", "gateway.cli", *argv],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 1 and "does not match its recorded SHA-256" in bad.stderr
    draft, _ = _cli(f"sqlite:///{db}", "plan", "show", "2", "--version", "2")  # a draft: shown
    assert draft["shown_version"] == 2


def _orm_mission_show(s: Any, number: str) -> dict[str, Any]:
    """``missions show --json`` from the ORM rows: the first mission of that number in the
    newest message in force, with its raw sets."""
    from gateway.store.views import mission_json

    recs = [
        r
        for r in _orm_mission_records(s, raw_sets=True)
        if r.status in _IN_FORCE and r.mission.mission_number == number
    ]
    newest = max(r.message_id for r in recs)
    return mission_json(next(r for r in recs if r.message_id == newest))


@pytest.mark.parametrize("number", ["Mission 01", "Mission 05"])
def test_missions_show_is_the_orm_show_and_imports_no_orm(populated: str, number: str) -> None:
    shown, orm = _cli(populated, "missions", "show", number)
    assert shown == _plain(_orm(populated, lambda s: _orm_mission_show(s, number)))
    assert shown["raw_sets"], "the mission's raw sets are shown"
    assert orm is False


def test_audit_verify_reads_core_tables_and_finds_each_tampering(
    populated: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`audit verify` walks the chain, the head and the approved versions' seals on Core
    tables (no ORM): intact on the populated database; on a copy with one record edited, one
    deleted, the head moved on and an approval seal changed, each shows, in order."""

    from sqlalchemy import create_engine, text

    key = Path(populated.removeprefix("sqlite:///")).parent / "approval.key"
    monkeypatch.setenv("GATEWAY_APPROVAL_KEY_FILE", str(key))  # the key that sealed plan 2
    rep, orm = _cli(populated, "audit", "verify")
    assert rep["ok"] is True and rep["records"] >= 8 and rep["head_seq"] == rep["records"]
    assert orm is False
    db = tmp_path / "tampered.db"
    eng = create_engine(_copy(populated, db))
    with eng.begin() as c:
        c.execute(text("UPDATE audit_record SET actor = 'mallory' WHERE seq = 3"))
        c.execute(text("DELETE FROM audit_record WHERE seq = 5"))
        c.execute(text("UPDATE audit_head SET seq = seq + 1"))
        c.execute(
            text(
                "UPDATE plan_version SET approval_seal = '00' || substr(approval_seal, 3) "
                "WHERE status = 'approved'"
            )
        )
    eng.dispose()
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, "--db", f"sqlite:///{db}", "audit", "verify", "--json"],
        capture_output=True,
        text=True,
    )
    assert json.loads(out.stderr.strip().splitlines()[-1]) == {"rc": 1, "orm": False}
    bad = json.loads(out.stdout)
    n = rep["records"]
    assert (bad["ok"], bad["records"], bad["head_seq"]) == (False, n - 1, n + 1)
    assert [(p["seq"], p["problem"], p.get("plan_id")) for p in bad["problems"]] == [
        (None, "seal", 2),
        (3, "edited", None),
        (6, "gap", None),
        (n + 1, "tail", None),
    ]
