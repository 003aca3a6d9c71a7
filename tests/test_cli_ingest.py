"""`gateway ingest`, `gateway missions`, `gateway airspaces`, `gateway db` with fixed argv, on
SQLite and PostgreSQL, over hand-written ADatP-3 messages (the real engine)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from gateway.cli import main

pytest.importorskip("gateway.adatp3.decode")

ATO = """\
EXER/BLUE FALCON/-//
MSGID/ATO/CAOC7/12/AUG/INI//
REF/A/ACO/CAOC7/011200ZAUG2026/3//
AKNLDG/YES//
TIMEFRAM/FROM:020600ZAUG2026/TO:030559ZAUG2026/-//
HEADING/TASKING//
TSKCNTRY/DE//
SVCTASK/F//
TASKUNIT/ISR SQN 51/ICAO:ETNS//
AMSNDAT/N/UAV101/-/-/-/-/ISR/RECCE/-/-/DEPLOC:ETNS/020700ZAUG/ARRLOC:ETNS/021900ZAUG//
MSNACFT/1/ACTYP:HERON/HAWK11/EO/-/-/-/32202//
AMSNLOC/020800ZAUG/021800ZAUG/ORBIT ALPHA/150/1/LATM:5430N00930E/LATM:5440N00950E//
GTGTLOC/P/TOT:021000ZAUG/NET:020950ZAUG/NLT:021010ZAUG/RADAR SITE/ID:TGT77/NONSHIP:RADAR/\
D1/ANTENNA/DMPIK:5435.500N00940.250E/-/-/-/-/1/OBSERVE/-//
AMPN/FREE TEXT WITH / SLASH AND KEY: VALUE//
AMSNDAT/N/UAV102/-/-/-/-/ISR/-/-/-/DEPLOC:ETNS/021000ZAUG/ARRLOC:ETNS/022200ZAUG//
MSNACFT/1/ACTYP:HERON/HAWK12/EO/-/-/-/32203//
AMSNLOC/021100ZAUG/022100ZAUG/ORBIT BRAVO/120/2/LATM:5410N00910E//
"""

ATO_CHG = ATO.replace("MSGID/ATO/CAOC7/12/AUG/INI//", "MSGID/ATO/CAOC7/12/AUG/CHG/1//").replace(
    "TOT:021000ZAUG", "TOT:021030ZAUG"
)

ACO = """\
MSGID/ACO/CAOC7/3/AUG/INI//
ACOID/NSEA/02A//
GEODATUM/W84//
PERIOD/020600ZAUG2026/030559ZAUG2026//
ACMID/ACM:ROZ/NAME:ROZ HAWK/CIRCLE/USE:UAV//
CIRCLE/LATM:5435N00940E/10NM//
EFFLEVEL/FLFL:FL050-FL150//
APERIOD/DISCRETE/020800ZAUG/021800ZAUG//
ACMID/ACM:ROA/NAME:TRAINING BOX/POLYGON/USE:TRNG/USE:UAV//
POLYGON/LATM:5400N00800E/LATM:5400N00900E/LATM:5330N00900E/LATM:5330N00800E//
EFFLEVEL/FLFL:FL010-FL100//
APERIOD/DISCRETE/030000ZAUG/030500ZAUG//
"""

BROKEN = """\
MSGID/ATO/CAOC7/13/AUG/INI//
TIMEFRAM/FROM:020600ZAUG2026/TO:030559ZAUG2026/-//
AMSNDAT/N/UAV201/-/-/-/-/ISR/-/-/-/DEPLOC:ETNS/029900ZAUG/ARRLOC:ETNS/022200ZAUG//
"""

ACO_CHG = """\
MSGID/ACO/CAOC7/3/AUG/CHG/1//
ACOID/NSEA/02A//
GEODATUM/W84//
PERIOD/020600ZAUG2026/030559ZAUG2026//
ACMSTAT/CHANGE//
ACMID/ACM:ROZ/NAME:ROZ HAWK/CIRCLE/USE:UAV//
CIRCLE/LATM:5435N00940E/12NM//
EFFLEVEL/FLFL:FL050-FL150//
APERIOD/DISCRETE/020800ZAUG/022000ZAUG//
ACMSTAT/ADD//
ACMID/ACM:ROZ/NAME:ROZ OWL/CIRCLE/USE:UAV//
CIRCLE/LATM:5500N01000E/5NM//
EFFLEVEL/FLFL:FL020-FL080//
APERIOD/DISCRETE/021000ZAUG/021400ZAUG//
ACMSTAT/DELETE/TRAINING BOX//
"""

CANX = """\
MSGID/MSGCORRCANX/CAOC7/20/AUG//
REF/A/ATO/CAOC7/020500ZAUG2026/12//
MSGCANX/ATO/CAOC7/12//
"""

MISSION_KEYS = {
    "message_id",
    "mission_number",
    "amc_mission_number",
    "package_id",
    "primary_mission_type",
    "secondary_mission_type",
    "country",
    "service",
    "unit",
    "departure",
    "recovery",
    "aircraft",
    "locations",
    "targets",
}
AIRSPACE_KEYS = {
    "message_id",
    "name",
    "acm_type",
    "usages",
    "shape",
    "geometry",
    "lower",
    "upper",
    "periods",
}


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    d = tmp_path / "in"
    d.mkdir()
    out = {}
    for name, text in (("ato", ATO), ("aco", ACO), ("chg", ATO_CHG), ("broken", BROKEN)):
        p = d / f"{name}.txt"
        p.write_text(text)
        out[name] = p
    return out


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> object:
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def test_ingest_lines_and_exit_status(
    db_url: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(capsys, "--db", db_url, "ingest", str(files["aco"]), str(files["ato"]))
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith(f"{files['aco']}:1: stored ACO CAOC7 3 as message #")
    assert "2 airspaces" in lines[0]
    assert lines[1].startswith(f"{files['ato']}:1: stored ATO CAOC7 12 as message #")
    assert "2 missions" in lines[1]
    code, out, _ = run(capsys, "--db", db_url, "ingest", str(files["ato"]))
    assert code == 0 and ": duplicate ATO CAOC7 12" in out
    code, out, _ = run(capsys, "--db", db_url, "ingest", str(files["chg"]))
    assert code == 0 and ": amended ATO CAOC7 12" in out


def test_rejected_message_fails_the_run_and_names_file_line_col(
    db_url: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(capsys, "--db", db_url, "ingest", str(files["broken"]), str(files["aco"]))
    assert code == 1
    first, error_line, *rest = out.splitlines()
    assert first.startswith(f"{files['broken']}:1: rejected ATO CAOC7 13")
    # file:line:col of the bad date-time group (line 3 of the file)
    assert error_line.strip().startswith(f"{files['broken']}:3:")
    assert any(": stored ACO" in x for x in rest)  # the other file still went in
    data = run_json(capsys, "--db", db_url, "db", "rejections")
    assert isinstance(data, list) and len(data) == 1
    assert data[0]["errors"][0]["line"] == 3


def test_ingest_folder_json(
    db_url: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(capsys, "--db", db_url, "ingest", "--json", str(files["ato"].parent))
    assert code == 1  # broken.txt is in the folder
    data = json.loads(out)
    statuses = sorted(m["status"] for m in data["messages"])
    # aco, ato, broken, chg in name order: chg amends the ato stored just before
    assert statuses == ["amended", "rejected", "stored", "stored"]
    assert data["summary"]["rejected"] == 1 and data["ok"] is False
    for m in data["messages"]:
        assert m["source"].startswith(str(files["ato"].parent))
    code, out, _ = run(
        capsys, "--db", db_url, "ingest", "--pattern", "a*.txt", str(files["ato"].parent)
    )
    assert code == 0 and len(out.splitlines()) == 2 and out.count(": duplicate") == 2


def test_missions_list_json_has_the_issue_keys(
    db_url: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run(capsys, "--db", db_url, "ingest", str(files["ato"]))
    data = run_json(capsys, "--db", db_url, "missions", "list")
    assert isinstance(data, list) and [m["mission_number"] for m in data] == ["UAV101", "UAV102"]
    m = data[0]
    assert set(m) >= MISSION_KEYS
    assert "raw_sets" not in m  # listings leave the verbatim sets out; `missions show` has them
    assert (m["country"], m["service"], m["unit"]) == ("DE", "F", "ISR SQN 51")
    assert m["primary_mission_type"] == "ISR" and m["secondary_mission_type"] == "RECCE"
    assert m["departure"] == m["departure"] | {"location": "ETNS", "time": "2026-08-02T07:00:00Z"}
    assert m["recovery"]["time"] == "2026-08-02T19:00:00Z"
    [ac] = m["aircraft"]
    assert (ac["count"], ac["type"], ac["callsign"]) == (1, "HERON", "HAWK11")
    assert set(ac["iff"]) >= {"mode1", "mode2", "mode3"}
    [loc] = m["locations"]
    assert loc["name"] == "ORBIT ALPHA" and loc["altitude_ft"] == 15000
    assert loc["start"] == "2026-08-02T08:00:00Z" and loc["stop"] == "2026-08-02T18:00:00Z"
    assert loc["points"] == [
        {"lat": pytest.approx(54.5), "lon": pytest.approx(9.5)},
        {"lat": pytest.approx(54 + 40 / 60), "lon": pytest.approx(9 + 50 / 60)},
    ]
    [tgt] = m["targets"]
    assert (tgt["name"], tgt["id"]) == ("RADAR SITE", "TGT77")
    assert (tgt["tot"], tgt["net"], tgt["nlt"]) == (
        "2026-08-02T10:00:00Z",
        "2026-08-02T09:50:00Z",
        "2026-08-02T10:10:00Z",
    )
    assert tgt["dmpi"]["lat"] == pytest.approx(54 + 35.5 / 60)
    assert tgt["dmpi"]["lon"] == pytest.approx(9 + 40.25 / 60)
    # text output: a table with one row per mission
    code, out, _ = run(capsys, "--db", db_url, "missions", "list")
    assert code == 0
    head, *rows = out.splitlines()
    assert head.split()[:2] == ["MSG", "MSN"] and len(rows) == 2
    assert "UAV101" in rows[0] and "HAWK11" in rows[0]


def test_missions_show_current_version(
    db_url: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run(capsys, "--db", db_url, "ingest", str(files["ato"]), str(files["chg"]))
    m = run_json(capsys, "--db", db_url, "missions", "show", "UAV101")
    assert isinstance(m, dict) and m["status"] == "amended"
    assert [r["set_id"] for r in m["raw_sets"]][:2] == ["AMSNDAT", "MSNACFT"]
    assert m["targets"][0]["tot"] == "2026-08-02T10:30:00Z"
    every = run_json(capsys, "--db", db_url, "missions", "list", "--all", "--mission", "UAV101")
    assert [x["status"] for x in every] == ["superseded", "amended"]  # type: ignore[index]
    code, out, _ = run(capsys, "--db", db_url, "missions", "show", "UAV101")
    assert code == 0 and "RADAR SITE" in out and "amended" in out
    code, _, err = run(capsys, "--db", db_url, "missions", "show", "NOPE")
    assert code == 1 and "NOPE" in err


def test_airspaces_list_json_and_active_at(
    db_url: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run(capsys, "--db", db_url, "ingest", str(files["aco"]))
    data = run_json(capsys, "--db", db_url, "airspaces", "list")
    assert isinstance(data, list) and [a["name"] for a in data] == ["ROZ HAWK", "TRAINING BOX"]
    circle, box = data
    assert set(circle) >= AIRSPACE_KEYS and set(box) >= AIRSPACE_KEYS
    assert circle["acm_type"] == "ROZ" and circle["usages"] == ["UAV"]
    assert circle["shape"] == "CIRCLE"
    assert circle["centre"] == {
        "lat": pytest.approx(54 + 35 / 60),
        "lon": pytest.approx(9 + 40 / 60),
    }
    assert circle["radius_m"] == pytest.approx(10 * 1852.0)
    ring = circle["geometry"]["coordinates"][0]
    assert circle["geometry"]["type"] == "Polygon" and ring[0] == ring[-1]
    # the outline is about 10 NM from the centre everywhere (lon, lat order)
    lat0 = math.radians(circle["centre"]["lat"])
    for lon, lat in ring[::9]:
        dy = (lat - circle["centre"]["lat"]) * 111_320
        dx = (lon - circle["centre"]["lon"]) * 111_320 * math.cos(lat0)
        assert math.hypot(dx, dy) == pytest.approx(18520, rel=0.01)
    assert circle["lower"] == {"value": 50, "unit": "FL", "reference": "FL"}
    assert circle["upper"] == {"value": 150, "unit": "FL", "reference": "FL"}
    assert circle["periods"][0]["start"] == "2026-08-02T08:00:00Z"
    assert circle["periods"][0]["end"] == "2026-08-02T18:00:00Z"
    assert box["geometry"]["type"] == "Polygon"
    assert box["geometry"]["coordinates"][0][:2] == [[8.0, 54.0], [9.0, 54.0]]
    assert box["usages"] == ["TRNG", "UAV"]

    def active(t: str) -> list[str]:
        got = run_json(capsys, "--db", db_url, "airspaces", "list", "--active-at", t)
        return [a["name"] for a in got]  # type: ignore[union-attr]

    assert active("2026-08-02T12:00:00Z") == ["ROZ HAWK"]
    assert active("2026-08-03T01:00:00+00:00") == ["TRAINING BOX"]
    assert active("2026-08-02T20:00") == []
    code, _, err = run(capsys, "--db", db_url, "airspaces", "list", "--active-at", "tuesday")
    assert code == 1 and "ISO-8601" in err
    code, out, _ = run(capsys, "--db", db_url, "airspaces", "list")
    assert code == 0 and "FL050" in out and "ROZ HAWK" in out


def test_ato_ref_links_to_its_aco(
    db_url: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run(capsys, "--db", db_url, "ingest", str(files["ato"]), str(files["aco"]))
    msgs = run_json(capsys, "--db", db_url, "db", "messages")
    assert isinstance(msgs, list)
    by_id = {m["identifier"]: m for m in msgs}
    assert by_id["ATO"]["references"] == [by_id["ACO"]["message_id"]]


def test_help_of_every_verb(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (
        ["ingest", "--help"],
        ["db", "--help"],
        ["missions", "list", "--help"],
        ["airspaces", "list", "--help"],
    ):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 0
        assert "--json" in capsys.readouterr().out or argv[0] == "db"


def test_missing_path_is_an_error(db_url: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "--db", db_url, "ingest", "/no/such/file.txt")
    assert code == 1 and "/no/such/file.txt" in err


def test_msgcorrcanx_cancels_the_ato(
    db_url: str, files: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    canx = tmp_path / "canx.txt"
    canx.write_text(CANX)
    run(capsys, "--db", db_url, "ingest", str(files["ato"]))
    code, out, _ = run(capsys, "--db", db_url, "ingest", str(canx))
    assert code == 0 and ": cancelled MSGCORRCANX CAOC7 20" in out
    assert run_json(capsys, "--db", db_url, "missions", "list") == []
    every = run_json(capsys, "--db", db_url, "missions", "list", "--all")
    assert {m["status"] for m in every} == {"cancelled"}  # type: ignore[union-attr]
    code, _, _ = run(capsys, "--db", db_url, "missions", "show", "UAV101")
    assert code == 1


def test_same_key_ini_is_kept_with_a_warning(
    db_url: str, files: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    again = tmp_path / "again.txt"
    again.write_text(ATO.replace("TOT:021000ZAUG", "TOT:021100ZAUG"))
    run(capsys, "--db", db_url, "ingest", str(files["ato"]))
    data = run_json(capsys, "--db", db_url, "ingest", str(again))
    [m] = data["messages"]  # type: ignore[index]
    assert m["status"] == "stored"
    assert any(w.get("rule") == "MSGID identity" for w in m["warnings"])
    shown = run_json(capsys, "--db", db_url, "missions", "show", "UAV101")
    assert shown["targets"][0]["tot"] == "2026-08-02T11:00:00Z"  # type: ignore[index]


def test_aco_change_applies_acm_by_acm(
    db_url: str, files: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    chg = tmp_path / "aco_chg.txt"
    chg.write_text(ACO_CHG)
    run(capsys, "--db", db_url, "ingest", str(files["aco"]))
    code, out, _ = run(capsys, "--db", db_url, "ingest", str(chg))
    assert code == 0 and ": amended ACO CAOC7 3" in out
    data = run_json(capsys, "--db", db_url, "airspaces", "list")
    by_name = {a["name"]: a for a in data}  # type: ignore[union-attr]
    assert set(by_name) == {"ROZ HAWK", "ROZ OWL"}  # TRAINING BOX deleted, OWL added
    assert by_name["ROZ HAWK"]["radius_m"] == pytest.approx(12 * 1852.0)
    assert by_name["ROZ HAWK"]["periods"][0]["end"] == "2026-08-02T20:00:00Z"
    assert {a["message_id"] for a in data} == {by_name["ROZ OWL"]["message_id"]}  # type: ignore[union-attr]
    every = run_json(capsys, "--db", db_url, "airspaces", "list", "--all")
    old = [a for a in every if a["status"] == "superseded"]  # type: ignore[union-attr]
    assert sorted(a["name"] for a in old) == ["ROZ HAWK", "TRAINING BOX"]


def test_strict_rejects_what_lenient_takes_with_warnings(
    db_url: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    # the fixture's AMSNDAT line is longer than the 69 characters a generator may write
    code, out, _ = run(capsys, "--db", db_url, "ingest", "--strict", "--json", str(files["ato"]))
    assert code == 1
    [m] = json.loads(out)["messages"]
    assert m["status"] == "rejected" and m["errors"][0]["rule"] == "ADATP3-LINE-LENGTH"
    assert m["errors"][0]["line"] == 10 and m["errors"][0]["source"] == str(files["ato"])
    code, out, _ = run(capsys, "--db", db_url, "ingest", "--strict", str(files["ato"]))
    assert code == 1 and f"{files['ato']}:10:70:" in out
    lenient = run_json(capsys, "--db", db_url, "ingest", str(files["ato"]))
    [m] = lenient["messages"]  # type: ignore[index]
    assert m["status"] == "stored"
    assert any(w["rule"] == "ADATP3-LINE-LENGTH" and w["line"] == 10 for w in m["warnings"])
    msgs = run_json(capsys, "--db", db_url, "db", "messages")
    assert msgs[0]["warnings"] == m["warnings"]  # type: ignore[index]


def test_ingest_from_standard_input(
    db_url: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import io
    import sys

    class Stdin:
        buffer = io.BytesIO(ACO.encode())

    monkeypatch.setattr(sys, "stdin", Stdin)
    code, out, _ = run(capsys, "--db", db_url, "ingest", "-")
    assert code == 0 and out.startswith("<stdin>:1: stored ACO CAOC7 3")
