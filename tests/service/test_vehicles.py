"""The registry of vehicle links (gateway/app/vehicles.py, /vehicles, ``gateway vehicles``) and
uploads by link name (``POST /uploads`` ``vehicle``; a raw ``vsm`` is an admin's audited
test-range override)."""

from __future__ import annotations

import argparse
import json
import threading
from pathlib import Path

import pytest

from gateway.app import audit, vehicles
from gateway.errors import StoreError, ValidationError

from .conftest import approved_plan
from .test_jobs import wait_job


def _records(engine, action: str) -> list[dict]:  # type: ignore[no-untyped-def]
    return audit.list_records(engine, action=action)


# --------------------------------------------------------------------------- the application


def test_add_list_show_disable_delete_audited(svc) -> None:  # type: ignore[no-untyped-def]
    eng = svc.engine
    d = vehicles.add_link(
        eng,
        "reaper-01",
        "udp://Range.Example:06001",
        vsm_id="0x1B000042",
        cucs_id=455081985,
        description="Range 3 ground data terminal",
        by="alice",
    )
    assert d["vsm"] == "udp://range.example:6001"  # normalised as consumer endpoints are
    assert (d["vsm_id"], d["vsm_id_hex"]) == (0x1B000042, "0x1B000042")
    assert d["cucs_id"] == 455081985 and d["enabled"] and d["created_by"] == "alice"
    vehicles.add_link(eng, "sim", "udp://127.0.0.1:9", by="alice")
    assert [x["name"] for x in vehicles.list_links(eng)] == ["reaper-01", "sim"]
    assert vehicles.get_link(eng, "sim")["vsm_id"] is None  # the upload client's default
    added = _records(eng, "vehicle.added")
    assert [r["target"] for r in added] == ["vehicle:reaper-01", "vehicle:sim"]
    assert added[0]["actor"] == "alice" and added[0]["details"]["vsm_id"] == 0x1B000042

    off = vehicles.disable_link(eng, "sim", by="bob")
    assert not off["enabled"] and off["disabled_by"] == "bob"
    assert [x["name"] for x in vehicles.list_links(eng, enabled=True)] == ["reaper-01"]
    assert [x["name"] for x in vehicles.list_links(eng, enabled=False)] == ["sim"]
    vehicles.disable_link(eng, "sim", by="bob")  # again: nothing changes, nothing recorded
    assert len(_records(eng, "vehicle.disabled")) == 1
    with pytest.raises(StoreError, match="is disabled"):
        vehicles.usable_link(eng, "sim")
    # a disabled link keeps its name: it cannot be registered again
    with pytest.raises(StoreError, match="exists"):
        vehicles.add_link(eng, "sim", "udp://127.0.0.1:10", by="alice")
    gone = vehicles.delete_link(eng, "sim", by="bob")
    assert gone["deleted"] and gone["name"] == "sim"
    assert _records(eng, "vehicle.deleted")[0]["details"] == {
        "vsm": "udp://127.0.0.1:9",
        "was_enabled": False,
    }
    with pytest.raises(StoreError, match="no vehicle link 'sim'"):
        vehicles.get_link(eng, "sim")
    assert audit.verify(eng).ok


@pytest.mark.parametrize(
    ("name", "vsm", "ids", "field"),
    [
        ("bad name", "udp://127.0.0.1:9", {}, "name"),
        ("sim\n", "udp://127.0.0.1:9", {}, "name"),  # a full-string match
        ("-sim", "udp://127.0.0.1:9", {}, "name"),
        ("x" * 129, "udp://127.0.0.1:9", {}, "name"),
        ("sim", "tcp://127.0.0.1:9", {}, "vsm"),
        ("sim", "udp://127.0.0.1:0", {}, "vsm"),
        ("sim", "udp://127.0.0.1:65536", {}, "vsm"),
        ("sim", "udp://127.0.0.1", {}, "vsm"),
        ("sim", "udp://127.0.0.1:9\n", {}, "vsm"),
        ("sim", " udp://127.0.0.1:9", {}, "vsm"),
        ("sim", "udp://127.0.0.1:9?ttl=3", {}, "vsm"),
        ("sim", "udp://-h:9", {}, "vsm"),
        ("sim", "udp://127.0.0.1:9", {"vsm_id": "0xFFFFFFFF"}, "vsm_id"),  # broadcast
        ("sim", "udp://127.0.0.1:9", {"vsm_id": -1}, "vsm_id"),
        ("sim", "udp://127.0.0.1:9", {"vsm_id": 2**32}, "vsm_id"),
        ("sim", "udp://127.0.0.1:9", {"cucs_id": "twelve"}, "cucs_id"),
        ("sim", "udp://127.0.0.1:9", {"cucs_id": True}, "cucs_id"),
    ],
)
def test_bad_links_are_refused_with_the_field(svc, name, vsm, ids, field) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValidationError) as exc:
        vehicles.add_link(svc.engine, name, vsm, by="t", **ids)
    assert exc.value.field == field
    assert vehicles.list_links(svc.engine) == []


def test_a_dli_id_of_32_bits_is_stored_whole(svc) -> None:  # type: ignore[no-untyped-def]
    """0xFFFFFFFE does not fit PostgreSQL's signed INTEGER: the column is BIGINT there."""
    d = vehicles.add_link(svc.engine, "big", "udp://127.0.0.1:9", vsm_id=0xFFFFFFFE, by="t")
    assert vehicles.get_link(svc.engine, "big")["vsm_id"] == 0xFFFFFFFE == d["vsm_id"]


def test_a_link_disabled_after_the_upload_was_accepted_stops_the_job(svc) -> None:  # type: ignore[no-untyped-def]
    link = vehicles.add_link(svc.engine, "sim", "udp://127.0.0.1:9", by="t")
    params = vehicles.upload_params(link)
    vehicles.check_still_usable(svc.engine, params)  # still usable: no error
    vehicles.disable_link(svc.engine, "sim", by="admin")
    with pytest.raises(StoreError, match="disabled"):
        vehicles.check_still_usable(svc.engine, params)
    vehicles.delete_link(svc.engine, "sim", by="admin")
    vehicles.add_link(svc.engine, "sim", "udp://127.0.0.1:10", by="t")  # same name, elsewhere
    with pytest.raises(ValidationError, match=r"now at udp://127\.0\.0\.1:10"):
        vehicles.check_still_usable(svc.engine, params)


# --------------------------------------------------------------------------- HTTP


def test_http_registry_roles_and_statuses(svc) -> None:  # type: ignore[no-untyped-def]
    c = svc.client
    body = {"name": "sim", "vsm": "udp://127.0.0.1:9", "vsm_id": "0x1B000001"}
    for role in ("viewer", "planner", "approver", "operator"):
        r = c.post("/vehicles", json=body, headers=svc.h(role))
        assert r.status_code == 403, (role, r.text)
    r = c.post("/vehicles", json=body, headers=svc.h("admin"))
    assert r.status_code == 201, r.text
    assert r.json()["vsm_id"] == 0x1B000001 and r.json()["created_by"] == "admin"
    assert c.post("/vehicles", json=body, headers=svc.h("admin")).status_code == 409
    bad = c.post("/vehicles", json=body | {"name": "x", "vsm": "udp://h:0"}, headers=svc.h("admin"))
    assert bad.status_code == 422 and bad.json()["field"] == "vsm"
    for role in ("viewer", "planner", "approver", "operator", "admin"):
        got = c.get("/vehicles", headers=svc.h(role))
        assert got.status_code == 200 and [x["name"] for x in got.json()] == ["sim"]
    assert c.get("/vehicles/sim", headers=svc.h("viewer")).json()["vsm"] == "udp://127.0.0.1:9"
    assert c.get("/vehicles/nope", headers=svc.h("viewer")).status_code == 404
    assert c.delete("/vehicles/sim", headers=svc.h("operator")).status_code == 403
    assert c.delete("/vehicles/nope", headers=svc.h("admin")).status_code == 404
    off = c.delete("/vehicles/sim", headers=svc.h("admin"))
    assert off.status_code == 200 and off.json()["enabled"] is False
    assert c.get("/vehicles?enabled=true", headers=svc.h("viewer")).json() == []
    # enabled=false: the disabled links only (it listed every link)
    off_only = c.get("/vehicles?enabled=false", headers=svc.h("viewer")).json()
    assert [x["name"] for x in off_only] == ["sim"] and off_only[0]["enabled"] is False
    assert len(c.get("/vehicles", headers=svc.h("viewer")).json()) == 1
    purged = c.delete("/vehicles/sim?purge=true", headers=svc.h("admin"))
    assert purged.status_code == 200 and purged.json()["deleted"] is True
    assert c.get("/vehicles", headers=svc.h("viewer")).json() == []
    actions = [r["action"] for r in audit.list_records(svc.engine, action="vehicle.*")]
    assert actions == ["vehicle.added", "vehicle.disabled", "vehicle.deleted"]
    refused = audit.list_records(svc.engine, action="request.refused")
    assert {r["details"]["route"] for r in refused} >= {"/vehicles", "/vehicles/{name}"}


def test_uploads_go_to_a_registered_enabled_link(svc) -> None:  # type: ignore[no-untyped-def]
    c = svc.client
    pid = approved_plan(svc)
    op = svc.h("operator")
    vehicles.add_link(svc.engine, "dead", "udp://127.0.0.1:9", by="admin")
    vehicles.disable_link(svc.engine, "dead", by="admin")
    # unknown link: 404; disabled link: 409, audited with the link's name
    r = c.post("/uploads", json={"plan_id": pid, "vehicle": "nope"}, headers=op)
    assert r.status_code == 404 and "no vehicle link 'nope'" in r.json()["message"]
    r = c.post("/uploads", json={"plan_id": pid, "vehicle": "dead"}, headers=op)
    assert r.status_code == 409 and "disabled" in r.json()["message"], r.text
    refused = audit.list_records(svc.engine, action="upload.refused")
    assert refused[-1]["details"]["vehicle"] == "dead" and refused[-1]["outcome"] == "refused"
    # neither, or both: 422
    for body in ({"plan_id": pid}, {"plan_id": pid, "vehicle": "dead", "vsm": "udp://h:9"}):
        r = c.post("/uploads", json=body, headers=op)
        assert r.status_code == 422 and r.json()["field"] == "vehicle", r.text
    r = c.post(
        "/uploads",
        json={"plan_id": pid, "vehicle": "dead", "test_range_reason": "x" * 5},
        headers=op,
    )
    assert r.status_code == 422 and r.json()["field"] == "test_range_reason"
    # a viewer may not upload at all
    assert (
        c.post(
            "/uploads", json={"plan_id": pid, "vehicle": "dead"}, headers=svc.h("viewer")
        ).status_code
        == 403
    )
    assert not audit.list_records(svc.engine, action="job.upload.started")


def test_a_raw_address_is_an_admins_audited_test_range_override(svc) -> None:  # type: ignore[no-untyped-def]
    c = svc.client
    pid = approved_plan(svc)
    raw = {"plan_id": pid, "vsm": "udp://127.0.0.1:9", "timeout_s": 1}
    r = c.post("/uploads", json=raw | {"test_range_reason": "range 3"}, headers=svc.h("operator"))
    assert r.status_code == 403 and "unregistered address" in r.json()["message"], r.text
    assert r.json()["error"] == "UploadTargetRefused" and r.json()["field"] == "vsm"
    r = c.post("/uploads", json=raw, headers=svc.h("admin"))  # an admin must say why
    assert r.status_code == 403, r.text
    refused = audit.list_records(svc.engine, action="upload.refused")
    assert [x["details"]["role"] for x in refused] == ["operator", "admin"]
    r = c.post(
        "/uploads", json=raw | {"test_range_reason": "range 3 trial"}, headers=svc.h("admin")
    )
    assert r.status_code == 202, r.text
    assert r.json()["params"]["vehicle"] is None
    assert r.json()["params"]["test_range_reason"] == "range 3 trial"
    (o,) = audit.list_records(svc.engine, action="upload.test_range_override")
    assert o["actor"] == "admin" and o["details"] == {
        "vsm": "udp://127.0.0.1:9",
        "reason": "range 3 trial",
    }
    wait_job(svc, r.json()["id"])


def test_upload_by_name_uses_the_links_dli_ids(svc_sqlite) -> None:  # type: ignore[no-untyped-def]
    """The link's VSM ID is the one the client talks to (a simulator with another ID than the
    default is reached) and its CUCS ID is ours on the wire; the job's parameters and its
    audit record name the link."""
    from gateway.dli_upload.codec import decode_datagram
    from gateway.dli_upload.recorder import read_recording
    from gateway.dli_upload.transport import open_socket, parse_udp_url, run_vsm
    from gateway.dli_upload.vsm import VsmConfig, VsmSimulator

    svc = svc_sqlite
    pid = approved_plan(svc)
    sock = open_socket(parse_udp_url("udp://127.0.0.1:0", allow_port_zero=True))
    port = sock.getsockname()[1]
    stop = threading.Event()
    sim = VsmSimulator(VsmConfig(vsm_id=0x1B000042))
    t = threading.Thread(
        target=run_vsm,
        args=(sim, sock),
        kwargs={"should_stop": stop.is_set, "duration": 60},
        daemon=True,
    )
    t.start()
    link = {
        "name": "reaper-42",
        "vsm": f"udp://127.0.0.1:{port}",
        "vsm_id": "0x1B000042",
        "cucs_id": "0x1B200077",
        "description": "simulator",
    }
    assert svc.client.post("/vehicles", json=link, headers=svc.h("admin")).status_code == 201
    try:
        r = svc.client.post(
            "/uploads",
            json={"plan_id": pid, "vehicle": "reaper-42", "timeout_s": 30},
            headers=svc.h("operator"),
        )
        assert r.status_code == 202, r.text
        d = wait_job(svc, r.json()["id"])
    finally:
        stop.set()
        t.join(5)
        sock.close()
    assert d["state"] == "succeeded", d["error"]
    assert d["result"]["status"] == "verified"
    p = d["params"]
    assert (p["vehicle"], p["vsm"], p["vsm_id"], p["cucs_id"]) == (
        "reaper-42",
        f"udp://127.0.0.1:{port}",
        0x1B000042,
        0x1B200077,
    )
    (started,) = audit.list_records(svc.engine, action="job.upload.started")
    assert started["details"]["params"]["vehicle"] == "reaper-42"
    rec = svc.app.state.runner.workroot / str(d["id"]) / "recording.mcap"
    sent = {
        m.source_id
        for _, direction, dg in read_recording(rec)
        if direction == "tx"
        for m in decode_datagram(dg, strict=False)
    }
    assert sent == {0x1B200077}


# --------------------------------------------------------------------------- CLI


def _cli(db: str, *args: str) -> int:
    from gateway.cli import main

    return main(["--db", db, *args])


def test_cli_add_list_show_remove(db_url: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert _cli(db_url, "vehicles", "add", "sim", "--vsm", "udp://127.0.0.1:9",
                "--vsm-id", "0x1B000042", "--description", "bench", "--by", "alice") == 0  # fmt: skip
    assert "sim: udp://127.0.0.1:9 (vsm-id 0x1B000042" in capsys.readouterr().out
    assert _cli(db_url, "vehicles", "add", "sim", "--vsm", "udp://127.0.0.1:9") == 1
    assert "exists" in capsys.readouterr().err
    assert _cli(db_url, "vehicles", "add", "b", "--vsm", "udp://h:9", "--cucs-id", "x") == 1
    assert "cucs_id" in capsys.readouterr().err
    assert _cli(db_url, "vehicles", "list", "--json") == 0
    (d,) = json.loads(capsys.readouterr().out)
    assert (d["name"], d["vsm_id"], d["description"], d["created_by"]) == (
        "sim",
        0x1B000042,
        "bench",
        "alice",
    )
    assert _cli(db_url, "vehicles", "list") == 0
    out = capsys.readouterr().out
    assert "0x1B000042" in out and "enabled" in out and "default" in out
    assert _cli(db_url, "vehicles", "show", "sim", "--json") == 0
    assert json.loads(capsys.readouterr().out)["vsm"] == "udp://127.0.0.1:9"
    assert _cli(db_url, "vehicles", "show", "nope") == 1
    assert "no vehicle link 'nope'" in capsys.readouterr().err
    assert _cli(db_url, "vehicles", "remove", "sim", "--by", "bob") == 0
    assert "sim: disabled" in capsys.readouterr().out
    assert _cli(db_url, "vehicles", "list", "--enabled", "--json") == 0
    assert json.loads(capsys.readouterr().out) == []
    assert _cli(db_url, "vehicles", "list", "--disabled", "--json") == 0
    assert [x["name"] for x in json.loads(capsys.readouterr().out)] == ["sim"]
    assert _cli(db_url, "vehicles", "remove", "sim", "--delete", "--json") == 0
    assert json.loads(capsys.readouterr().out)["deleted"] is True
    assert _cli(db_url, "vehicles", "list", "--json") == 0
    assert json.loads(capsys.readouterr().out) == []


def test_cli_every_argument_has_help() -> None:
    from gateway.cli import build_parser

    parser = build_parser("vehicles")
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    verb = sub.choices["vehicles"]
    actions = next(a for a in verb._actions if isinstance(a, argparse._SubParsersAction))
    assert set(actions.choices) == {"add", "list", "show", "remove"}
    for name, p in actions.choices.items():
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            assert a.help and a.help != argparse.SUPPRESS, (name, a.dest)


def test_cli_upload_by_vehicle_refusals(
    db_url: str, approved_demo_crd: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``gateway upload --vehicle``: an unknown or disabled link is refused before anything is
    sent, and the link's IDs are not mixed with --vsm-id / --cucs-id."""
    assert _cli(db_url, "vehicles", "add", "sim", "--vsm", "udp://127.0.0.1:9") == 0
    capsys.readouterr()
    crd = str(approved_demo_crd)
    assert _cli(db_url, "upload", crd, "--vehicle", "nope") == 1
    assert "no vehicle link 'nope'" in capsys.readouterr().err
    assert _cli(db_url, "upload", crd, "--vehicle", "sim", "--vsm-id", "0x1") == 1
    assert "--vsm-id does not go with --vehicle" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # --vehicle and --vsm: a usage error
        _cli(db_url, "upload", crd, "--vehicle", "sim", "--vsm", "udp://127.0.0.1:9")
    assert _cli(db_url, "vehicles", "remove", "sim") == 0
    assert _cli(db_url, "upload", crd, "--vehicle", "sim") == 1
    assert "is disabled" in capsys.readouterr().err


# ------------------------------------------------------------------ one upload per vehicle


def test_one_active_upload_per_vehicle_and_per_plan(db_url: str) -> None:
    """An upload holds two exclusive keys, its plan and its VSM address: a second upload to
    the same vehicle (of another plan) is refused like a second upload of the same plan;
    other pairs go ahead. Before, only the plan was held, and two plans could be sent to one
    VSM at once, interleaving their mission sequences."""
    from gateway.app.jobs import create_job, register_kind
    from gateway.store import open_database

    register_kind("upload", lambda ctx, p: {})
    eng = open_database(db_url)
    try:

        def up(plan: int, vsm: str) -> int:
            keys = [f"upload:plan:{plan}", f"upload:vsm:{vsm}"]
            return create_job(eng, "upload", {}, owner="op", exclusive_key=keys)

        first = up(1, "udp://10.0.0.1:6001")
        with pytest.raises(StoreError) as exc:
            up(2, "udp://10.0.0.1:6001")  # same vehicle, other plan
        assert exc.value.field == "exclusive_key" and "upload:vsm:udp://10.0.0.1:6001" in str(
            exc.value
        )
        assert f"job {first}" in str(exc.value)
        with pytest.raises(StoreError) as exc:
            up(1, "udp://10.0.0.2:6001")  # same plan, other vehicle
        assert "upload:plan:1" in str(exc.value) and "upload:vsm" not in str(exc.value)
        up(2, "udp://10.0.0.2:6001")  # neither held: accepted
        refused = [r for r in _records(eng, "job.upload.started") if r["outcome"] == "refused"]
        assert [r["target"] for r in refused] == [
            "upload:vsm:udp://10.0.0.1:6001",
            "upload:plan:1",
        ]
        with pytest.raises(ValidationError):
            create_job(eng, "upload", {}, owner="op", exclusive_key=["upload:plan:3", "a b"])
    finally:
        eng.dispose()


def test_an_upload_holds_its_plan_and_its_vehicle(svc) -> None:  # type: ignore[no-untyped-def]
    pid = approved_plan(svc)
    vehicles.add_link(svc.engine, "uav-7", "udp://127.0.0.1:9", by="admin")
    r = svc.client.post(
        "/uploads", json={"plan_id": pid, "vehicle": "uav-7"}, headers=svc.h("operator")
    )
    assert r.status_code == 202, r.text
    assert r.json()["exclusive_key"].split(" ") == [
        f"upload:plan:{pid}",
        "upload:vsm:udp://127.0.0.1:9",
    ]
    job = r.json()["id"]  # nothing answers at port 9: end the job before the service goes
    svc.client.post(f"/uploads/{job}/cancel", headers=svc.h("operator"))
    assert wait_job(svc, job)["state"] in ("cancelled", "failed")
