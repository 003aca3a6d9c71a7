"""The audit hash chain: every edit, deletion, insertion or cut tail is found."""

from __future__ import annotations

import itertools
import json
import threading

import pytest
from hypothesis import given
from hypothesis import strategies as st
from sqlalchemy import delete, select, update

from gateway.app import audit
from gateway.store import open_database
from gateway.store.base import StoreSession
from gateway.store.service import AuditHeadRow, AuditRow


@pytest.fixture
def eng(db_url):  # type: ignore[no-untyped-def]
    e = open_database(db_url)
    for i in range(6):
        audit.append(e, f"u{i % 2}", "plan.created", target=f"plan:{i}", details={"i": i})
    yield e
    e.dispose()


def test_intact_chain_verifies(eng) -> None:
    rep = audit.verify(eng)
    assert rep.ok and rep.records == 6 and rep.head_seq == 6


@pytest.mark.parametrize(
    "field,value",
    [
        ("actor", "mallory"),
        ("action", "plan.deleted"),
        ("details", {"i": 99}),
        ("outcome", "failed"),
    ],
)
def test_edited_record_is_found(eng, field, value) -> None:
    with StoreSession(eng) as s, s.begin():
        s.execute(update(AuditRow).where(AuditRow.seq == 3).values({field: value}))
    rep = audit.verify(eng)
    assert not rep.ok
    assert [p["seq"] for p in rep.problems if p["problem"] == "edited"] == [3]


def test_rehashed_edit_breaks_the_next_link(eng) -> None:
    with StoreSession(eng) as s, s.begin():
        r = s.scalar(select(AuditRow).where(AuditRow.seq == 2))
        r.actor = "mallory"
        r.hash = audit.row_hash(r)
    rep = audit.verify(eng)
    assert any(p["seq"] == 3 and p["problem"] == "link" for p in rep.problems)


def test_deleted_record_is_found(eng) -> None:
    with StoreSession(eng) as s, s.begin():
        s.execute(delete(AuditRow).where(AuditRow.seq == 4))
    rep = audit.verify(eng)
    assert any(p["problem"] == "gap" and p["seq"] == 5 for p in rep.problems)


def test_deleted_tail_is_found(eng) -> None:
    with StoreSession(eng) as s, s.begin():
        s.execute(delete(AuditRow).where(AuditRow.seq == 6))
    rep = audit.verify(eng)
    assert any(p["problem"] == "tail" for p in rep.problems)
    with StoreSession(eng) as s, s.begin():  # and rewinding the head too is a changed hash
        s.execute(delete(AuditHeadRow))
    assert not audit.verify(eng).ok


def test_concurrent_appends_stay_a_chain(eng) -> None:
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for i in range(10):
                audit.append(eng, f"t{k}", "message.stored", target=f"m:{k}:{i}")
        except BaseException as exc:  # pragma: no cover - shown below
            errors.append(exc)

    ts = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(60)
    assert not errors
    rep = audit.verify(eng)
    assert rep.ok and rep.records == 46


def test_cli_list_and_verify(eng, db_url, capsys) -> None:
    from gateway.cli import main

    def run(*args: str) -> tuple[int, str]:
        code = main(["--db", db_url, "audit", *args])
        return code, capsys.readouterr().out

    code, out = run("list", "--json", "--actor", "u1")
    assert code == 0
    assert [r["target"] for r in json.loads(out)] == ["plan:1", "plan:3", "plan:5"]
    code, out = run("list", "--json", "--action", "plan.*", "--limit", "2")
    assert len(json.loads(out)) == 2
    code, out = run("verify")
    assert code == 0 and "OK" in out
    with StoreSession(eng) as s, s.begin():
        s.execute(update(AuditRow).where(AuditRow.seq == 1).values(target="plan:666"))
    code, out = run("verify", "--json")
    assert code == 1
    assert json.loads(out)["problems"][0]["seq"] == 1


def test_batch_append_chains_like_single_appends(eng) -> None:
    """append_many_in reserves a run of sequence numbers and chains the hashes in memory: the
    result verifies, and each record's hash is the one its fields give."""
    recs = [
        {"actor": "ops", "action": "message.stored", "target": f"message:{i}", "details": {"n": i}}
        for i in range(5)
    ]
    with StoreSession(eng) as s, s.begin():
        seqs = audit.append_many_in(s, recs)
    assert seqs == [7, 8, 9, 10, 11]
    audit.append(eng, "u0", "plan.created", target="plan:x")  # a single append continues it
    rep = audit.verify(eng)
    assert rep.ok and rep.records == 12 and rep.head_seq == 12
    with StoreSession(eng) as s:
        rows = list(s.scalars(select(AuditRow).where(AuditRow.seq >= 7).order_by(AuditRow.seq)))
    assert [r.details for r in rows[:5]] == [{"n": i} for i in range(5)]
    assert all(b.prev_hash == a.hash for a, b in itertools.pairwise(rows))
    # editing one record of the batch is found
    with StoreSession(eng) as s, s.begin():
        s.execute(update(AuditRow).where(AuditRow.seq == 9).values(actor="mallory"))
    assert [p["seq"] for p in audit.verify(eng).problems] == [9]


def test_batch_append_on_empty_trail_and_bad_outcome(db_url) -> None:
    e = open_database(db_url)
    try:
        with pytest.raises(ValueError), StoreSession(e) as s, s.begin():
            audit.append_many_in(s, [{"actor": "a", "action": "x", "outcome": "maybe"}])
        with StoreSession(e) as s, s.begin():
            assert audit.append_many_in(s, []) == []
            assert audit.append_many_in(
                s, [{"actor": "a", "action": f"x{i}"} for i in range(3)]
            ) == [1, 2, 3]
        assert audit.verify(e).ok and audit.verify(e).records == 3
    finally:
        e.dispose()


@given(
    st.dictionaries(
        st.text(max_size=8),
        st.one_of(
            st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False), st.text(max_size=8)
        ),
        max_size=6,
    )
)
def test_canonical_flat_dict_equals_its_json_round_trip(d: dict) -> None:  # type: ignore[type-arg]
    """The short cut for flat dicts of plain values gives what the JSON round trip gives."""
    assert audit.canonical(d) == json.loads(json.dumps(d, sort_keys=True, default=str))


def _rewrite_chain_from(eng, seq: int, **changes: object) -> None:  # type: ignore[no-untyped-def]
    """What an attacker with write access would do: edit record ``seq`` and recompute every
    hash from there on, and the head, so that the chain alone verifies."""
    with StoreSession(eng) as s, s.begin():
        rows = list(s.scalars(select(AuditRow).where(AuditRow.seq >= seq).order_by(AuditRow.seq)))
        prev = s.scalar(select(AuditRow.hash).where(AuditRow.seq == seq - 1)) or audit.GENESIS
        for k, r in enumerate(rows):
            if k == 0:
                for key, v in changes.items():
                    setattr(r, key, v)
            r.prev_hash = prev
            r.hash = audit.row_hash(r)
            prev = r.hash
        head = s.get(AuditHeadRow, 1)
        head.hash = prev


def test_anchor_shows_a_rewritten_chain(eng, db_url, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """A rewrite of the chain from an edited record on passes the chain check, but not the
    check against a head anchored before; a chain that only grew keeps its anchors."""
    from gateway.cli import main

    out_file = tmp_path / "anchors.jsonl"
    assert main(["--db", db_url, "audit", "anchor", "--out", str(out_file), "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert a["seq"] == 6 and len(a["hash"]) == 64
    audit.append(eng, "u9", "plan.created", target="plan:9")  # the trail grows: still fine
    assert main(["--db", db_url, "audit", "anchor", "--out", str(out_file)]) == 0
    capsys.readouterr()
    assert len(out_file.read_text().splitlines()) == 2
    assert main(["--db", db_url, "audit", "verify", "--anchor", str(out_file)]) == 0
    capsys.readouterr()

    _rewrite_chain_from(eng, 3, actor="mallory")
    assert audit.verify(eng).ok  # the chain alone cannot tell
    rep = audit.verify(eng, [a])
    assert not rep.ok and [p["problem"] for p in rep.problems] == ["anchor"]
    code = main(["--db", db_url, "audit", "verify", "--anchor", str(out_file), "--json"])
    problems = json.loads(capsys.readouterr().out)["problems"]
    assert code == 1 and {p["seq"] for p in problems} == {6, 7}


def test_anchor_of_a_cut_trail_and_bad_anchor_file(eng, db_url, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from gateway.cli import main

    a = audit.anchor(eng)
    with StoreSession(eng) as s, s.begin():
        s.execute(delete(AuditRow).where(AuditRow.seq >= 5))
        s.execute(update(AuditHeadRow).values(seq=4))
    _rewrite_chain_from(eng, 4)
    assert audit.verify(eng).ok
    [p] = audit.verify(eng, [a]).problems
    assert p["seq"] == 6 and "gone" in p["message"]
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"seq": 1, "hash": "ab"}\n')
    assert main(["--db", db_url, "audit", "verify", "--anchor", str(bad)]) != 0
    err = capsys.readouterr().err
    assert "bad.jsonl:1" in err and "64-digit" in err


def test_api_audit_head_is_an_anchor(svc_sqlite) -> None:  # type: ignore[no-untyped-def]
    """GET /audit/head (admin only) gives the head an outside system keeps as an anchor; the
    records made since the users were added (user.added ...) are counted in it."""
    svc = svc_sqlite
    assert svc.client.get("/audit/head", headers=svc.h("viewer")).status_code == 403
    r = svc.client.get("/audit/head", headers=svc.h("admin"))
    assert r.status_code == 200
    a = r.json()
    assert a["seq"] == audit.verify(svc.engine).head_seq and len(a["hash"]) == 64
    assert audit.verify(svc.engine, [a]).ok
