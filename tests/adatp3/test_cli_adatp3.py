"""``gateway adatp3 parse|check|format|catalogue`` end to end (in process)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gateway.adatp3 import message_key, parse
from gateway.cli import main

TWO = """\
EXER/BLUE FLAG 26//
MSGID/ACO/CAOC1/7/DEC/INI//
ACOID/BF26/13A//
GEODATUM/W84//
PERIOD/130600ZDEC2026/140559ZDEC2026//
ACMID/ACM:ROZ/NAME:ORBIT ONE/CIRCLE/USE:UAV//
CIRCLE/LATM:5200N00500E/10KM//
EFFLEVEL/FLFL:FL010-FL120//
BT

EXER/BLUE FLAG 26//
MSGID/ACO/CAOC1/8/DEC/INI//
ACOID/BF26/13B//
GEODATUM/WGS84//
PERIOD/130600ZDEC2026/140559ZDEC2026//
ACMID/ACM:ROZ/NAME:ORBIT TWO/CIRCLE/USE:UAV//
CIRCLE/LATM:5200N00500E/10KM//
EFFLEVEL/FLFL:FL010-FL120//
"""


@pytest.fixture
def two(tmp_path: Path) -> Path:
    p = tmp_path / "two.aco"
    p.write_text(TWO)
    return p


def test_parse_json_positions_refer_to_the_file(
    two: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["adatp3", "parse", str(two), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [m["start_line"] for m in out] == [1, 11]
    second = out[1]
    assert second["identifier"] == "ACO"
    geodatum = next(s for s in second["sets"] if s["set_id"] == "GEODATUM")
    assert (geodatum["line"], geodatum["fields"][0]["line"], geodatum["fields"][0]["column"]) == (
        14,
        14,
        10,
    )
    acmid = next(s for s in out[0]["sets"] if s["set_id"] == "ACMID")
    assert acmid["fields"][0] == {
        "position": 1,
        "value": "ROZ",
        "descriptor": "ACM",
        "line": 6,
        "column": 7,
    }
    assert out[0]["trailer"] == ["BT"]


def test_parse_text_output(two: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["adatp3", "parse", str(two)]) == 0
    out = capsys.readouterr().out
    assert "14:1 GEODATUM (linear)" in out and "14:10 [1] WGS84" in out


def test_check_lenient_and_strict(two: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["adatp3", "check", str(two)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out == [
        f"{two}:14:10: warning: [GEODATUM/field 1] field 1 (geodetic datum): 'WGS84' is not a "
        "code of datums (dialect nato) (ADATP3-FIELD-CODE)"
    ]
    assert main(["adatp3", "check", str(two), "--strict"]) == 1
    assert ": error: [GEODATUM/field 1]" in capsys.readouterr().out
    assert main(["adatp3", "check", str(two), "--strict", "--dialect", "any"]) == 0
    assert "ok (2 messages)" in capsys.readouterr().out


def test_check_json(two: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["adatp3", "check", str(two), "--strict", "--json"]) == 1
    rep = json.loads(capsys.readouterr().out)
    assert (rep["ok"], rep["errors"], rep["warnings"]) == (False, 1, 0)
    prob = rep["messages"][1]["problems"][0]
    assert prob["rule"] == "ADATP3-FIELD-CODE" and prob["line"] == 14 and prob["field"] == 1


def test_check_reads_typed_fields(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A field the catalogue's classes allow but that cannot be read (longitude 195 degrees in
    the second message) is an error of ``check`` in both modes, located in the file."""
    bad = tmp_path / "bad.aco"
    text = TWO.rsplit("CIRCLE/LATM:5200N00500E/", 1)
    bad.write_text(text[0] + "CIRCLE/LATM:5200N19500E/" + text[1])
    for strict in ([], ["--strict"]):
        assert main(["adatp3", "check", str(bad), "--dialect", "any", *strict]) == 1
        assert capsys.readouterr().out.splitlines() == [
            f"{bad}:17:8: error: [CIRCLE/field 1] longitude out of range in '5200N19500E' "
            "(position-range)"
        ]
    assert main(["adatp3", "check", str(bad), "--dialect", "any", "--json"]) == 1
    rep = json.loads(capsys.readouterr().out)
    assert (rep["ok"], rep["errors"]) == (False, 1) and rep["messages"][0]["problems"] == []
    (prob,) = rep["messages"][1]["problems"]
    assert (prob["line"], prob["column"], prob["set_id"], prob["field"], prob["rule"]) == (
        17,
        8,
        "CIRCLE",
        1,
        "position-range",
    )


def test_check_catalogue_file(
    two: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    extra = tmp_path / "cat.json"
    extra.write_text(json.dumps({"codes": {"datums": {"nato": ["W84", "WGS84"]}}}))
    assert main(["adatp3", "check", str(two), "--strict", "--catalogue", str(extra)]) == 0
    capsys.readouterr()


def test_check_unparsable_file_fails(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("no sets here\n")
    assert main(["adatp3", "check", str(bad)]) == 1
    assert "ADATP3-EMPTY" in capsys.readouterr().out
    binary = tmp_path / "bin.txt"
    binary.write_bytes(b"MSGID/\xff\xfe//\n")
    assert main(["adatp3", "parse", str(binary)]) == 1
    assert "ADATP3-ENCODING" in capsys.readouterr().err


def test_format_round_trips(two: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out.aco"
    assert main(["adatp3", "format", str(two), "-o", str(out)]) == 0
    text = out.read_text()
    assert all(len(ln) <= 69 for ln in text.splitlines())
    assert text.count("MSGID/ACO/") == 2
    second = TWO.split("BT\n\n")[1]
    assert message_key(parse(text.split("BT\n")[1])) == message_key(parse(second))
    assert main(["adatp3", "format", str(two)]) == 0
    assert capsys.readouterr().out == text


def test_format_refuses_unwritable(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("MSGID/GENADMIN/HQ//\nNARR/SEE HTTP://X.Y//\n")
    assert main(["adatp3", "format", str(bad)]) == 1
    assert "ADATP3-FIELD-SEPARATOR" in capsys.readouterr().err


def test_catalogue_listing(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["adatp3", "catalogue", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert sum(1 for r in rows if r["in_b2_2"]) == 104
    ato = next(r for r in rows if r["identifier"] == "ATO")
    assert ato["structure"] and ato["direction"] == "Rx" and ato["index_ref"] == "F058"
    assert main(["adatp3", "catalogue", "NOPE"]) == 1
    capsys.readouterr()


def test_check_real_aco(capsys: pytest.CaptureFixture[str]) -> None:
    from conftest import corpus_file

    path = corpus_file("adatp3", "esri_monterey_strike_aco.txt")
    assert main(["adatp3", "check", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert f"{path}:125:1: warning: blank line between sets (ADATP3-BLANK-LINE)" in out
    assert any(ln.startswith(f"{path}:843:") and "ADATP3-FIELD-DESCRIPTOR" in ln for ln in out)
    assert main(["adatp3", "check", str(path), "--strict"]) == 1
    assert all(": error: " in ln for ln in capsys.readouterr().out.splitlines())


def test_check_drops_each_message_before_the_collector_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """``check`` reads with the collector paused (``bulk_ingest``); no parsed set may still be
    alive when the pause ends, or the collector's first pass has the whole message to scan."""
    import contextlib
    import gc

    import gateway.adatp3.bulk as bulk
    from gateway.adatp3 import Set
    from gateway.adatp3.generator import format_message

    alive_at_end: list[int] = []
    real = bulk.bulk_ingest

    @contextlib.contextmanager
    def counting():  # type: ignore[no-untyped-def]
        with real():
            yield
            alive_at_end.append(
                sum(1 for o in gc.get_objects() if isinstance(o, Set) and id(o) not in before)
            )

    from bench.gen_adatp3 import generate_ato

    f = tmp_path / "ato.txt"
    f.write_text(format_message(parse(generate_ato(20))), encoding="ascii")
    # only the sets ``check`` makes count: the writer's parse above and earlier tests may leave
    # cyclic garbage that the collector has not reached yet (a full run left 12 such sets)
    gc.collect()
    kept = [o for o in gc.get_objects() if isinstance(o, Set)]  # held: their ids stay theirs
    before = {id(o) for o in kept}
    monkeypatch.setattr(bulk, "bulk_ingest", counting)
    assert main(["adatp3", "check", str(f)]) == 0
    assert "ok (1 message)" in capsys.readouterr().out
    assert alive_at_end == [0]
