"""Golden tests on the real-world messages in ../shared/corpora/adatp3/ (skipped when absent).

The expected values below were read off the files: the ATO missions by hand; the ACO table by
a throw-away script that reads the ACMID/shape/EFFLEVEL/APERIOD lines with plain string
operations (not the gateway's code), checked by hand against the file, with the two ACMs the
ICC sample garbles (notes/adatp3.md section 3.3) corrected by hand to what they mean:
``NAME:ISABELLA (XA)CIRCLE`` (a missing '/') and the ACMID of ``ABEL EAST MOA, CA`` that holds
its six polygon points itself. Vertex counts are as written (a closing point that repeats the
first is counted; two points run together without a '/' count as two).
"""

from __future__ import annotations

from datetime import UTC, datetime

import pytest
from _semantics_util import comparable, kept_sets, round_trip
from conftest import corpus_file

from gateway.adatp3.decode import decode
from gateway.adatp3.parser import parse
from gateway.model import AirspaceControlOrder, AirTaskingOrder, Circle, Corridor, Line, Polygon

ADATP3 = "adatp3"


def load(name: str, *, strict: bool = False):  # type: ignore[no-untyped-def]
    path = corpus_file(ADATP3, name)
    msg = parse(path.read_text(encoding="utf-8"), source=name, strict=False)
    return msg, decode(msg, strict=strict)


def jul(day_hhmm: str, year: int = 2016) -> datetime:
    """``DDHHMM`` in July of ``year`` (both samples are July 2016)."""
    return datetime(year, 7, int(day_hhmm[:2]), int(day_hhmm[2:4]), int(day_hhmm[4:6]), tzinfo=UTC)


def dm(deg: int, minutes: float) -> float:
    """Degrees and decimal minutes to degrees."""
    return deg + minutes / 60


# --------------------------------------------------------------------------------------------
# ATO (HEAD 32b7fa1): TSKGRPG/TASKUNIT tree, 14-field AMSNDAT, MSNACFT, ROUTE, GTGTLOC
# --------------------------------------------------------------------------------------------

#: number, unit, country, package, comao, alert, aircraft type, call sign, IFF mode 3,
#: route point names, target (TOT, NET, NLT, name, ID, category, DMPI id, description,
#: DMPI lat, DMPI lon, objective)
ATO_MISSIONS = [
    ("Mission 01", "USF0001", "US", "001", "ABC-123", "12H", "F16A", "DEVIL01", "2202",
     ["KMRY", "BEAR", "KMRY"],
     ("280950", "280948", "280953", "HANKSVILLE POWER PLANT", "XKM021", "PWRFAC", "TGT001", "GENERATOR",
      dm(38, 22.338), -dm(110, 42.225), "DESTROY")),
    ("Mission 02", "USF0001", "US", "002", "CDE-345", "5H", "F16B", "DEVIL02", "3203",
     ["KMRY", "BEAR", "KMRY"],
     ("281150", "281148", "281123", "BRIDGE HIGHWAY 95", "EDF024", "BRIDGE", "TGT002", "CENTER SPAN",
      dm(37, 53.466), -dm(110, 22.223), "DESTROY")),
    ("Mission 03", "USF0001", "US", "003", "AZR-215", "3H", "F16C", "DEVIL03", "3204",
     ["KMRY", "BEAR", "KMRY"],
     ("281429", "281426", "281428", "HOOVER DAM BYPASS", "XYM099", "BRIDGE", "TGT003", "CENTER SPAN",
      dm(36, 0.761), -dm(114, 44.469), "DESTROY")),
    ("Mission 04", "USF0002", "US", "004", "BGD-867", "12H", "F16C", "POIROT01", "2205",
     ["KMRY", "BEAR", "TIGER", "XYM043", "TIGER", "BEAR", "KMRY"],
     ("280250", "280248", "280253", "EUREKA AIRPORT", "XYM043", "AFLD", "TGT004", "RUNWAY",
      dm(39, 36.446), -dm(116, 0.160), "DISABLE RUNWAY")),
    ("Mission 05", "USF0002", "US", "005", "BGD-867", "6H", "F16C", "POIROT02", "2206",
     ["KMRY", "BEAR", "XKM045", "BEAR", "KMRY"],
     ("280600", "280558", "280603", "CARSON CITY AIRPORT", "XKM045", "AFLD", "TGT005", "RUNWAY",
      dm(39, 11.536), -dm(119, 44.064), "DISABLE RUNWAY")),
    ("Mission 06", "USF0002", "US", "006", "BGD-867", "6H", "F16C", "POIROT03", "2207",
     ["KMRY", "BEAR", "TIGER", "PUMA", "XKY756", "PUMA", "TIGER", "BEAR", "KMRY"],
     ("282200", "282158", "282203", "PALM SPRINGS AIRPORT", "XWE345", "AIRTOWER", "TGT006",
      "AIRFIELD CONTROL TOWER", dm(33, 49.386), -dm(116, 30.390), "DESTROY")),
    ("Mission 07", "UKF0001", "UK", "007", "ERE-765", "12H", "GR4", "MAGIC01", "8208",
     ["KMRY", "BEAR", "TIGER", "XKM986", "TIGER", "BEAR", "KMRY"],
     ("280950", "280948", "280953", "ANTI AIRCRAFT SITE 1", "XKM986", "AAA", "TGTAAA1", "GENERAL AREA",
      dm(40, 22.332), -dm(115, 42.215), "DESTROY")),
    ("Mission 08", "UKF0001", "UK", "008", "TYE-129", "5H", "GR4", "MAGIC02", "8209",
     ["KMRY", "BEAR", "TIGER", "EDF162", "TIGER", "BEAR", "KMRY"],
     ("281150", "281148", "281123", "ANTI AIRCRAFT SITE 2", "EDF162", "AAA", "TGTAAA2", "GENERAL AREA",
      dm(40, 2.316), -dm(115, 17.323), "DESTROY")),
    ("Mission 09", "UKF0002", "UK", "007", "ERE-765", "12H", "GR4", "MAGIC03", "8208",
     ["KMRY", "BEAR", "TIGER", "PUMA", "XKY756", "PUMA", "TIGER", "BEAR", "KMRY"],
     ("282334", "282330", "282338", "ANTI AIRCRAFT SITE 3", "XKY756", "AAA", "TGTAAA3", "GENERAL AREA",
      dm(35, 28.559), -dm(114, 33.312), "DESTROY")),
    ("Mission 10", "UKF0002", "UK", "008", "TYE-129", "5H", "GR4", "MAGIC04", "8209",
     ["KMRY", "BEAR", "TIGER", "PUMA", "XKY756", "PUMA", "TIGER", "BEAR", "KMRY"],
     ("282334", "282330", "282338", "ANTI AIRCRAFT SITE 4", "EDF162", "AAA", "TGTAAA4", "GENERAL AREA",
      dm(34, 57.251), -dm(114, 54.299), "DESTROY")),
]  # fmt: skip

#: What the earlier revision (47f38e5) changes: 11 JUL instead of 28 JUL, OCA instead of AI,
#: mission numbers without the blank, and three target fields.
REV_NUMBERS = [f"Mission0{i}" for i in range(1, 10)] + ["Mission010"]
REV_TARGET_CHANGES = {
    2: {"name": "HOOVER DAM", "category": "DAM", "dmpi": (dm(36, 0.970), -dm(114, 44.228))},
    5: {"dmpi_id": "TGT005"},
    8: {"dmpi_id": "TGTAAA1"},
    9: {"dmpi_id": "TGTAAA2"},
}


def check_ato(a: AirTaskingOrder, *, rev: bool) -> None:
    day = "11" if rev else "28"
    h = a.header
    assert (h.identifier, h.originator, h.serial, h.month, h.qualifier) == (
        "ATO",
        "JPECT",
        "1",
        "MAR",
        "INI",
    )
    assert h.exercise == "MONTEREY STRIKE" and h.acknowledge is False
    assert h.classification is not None and h.classification.marking == "UNCLASSIFIED"
    assert h.period_start == jul(day + "0001") and h.period_end == jul(day + "2359")
    [ref] = h.references
    assert (ref.serial_letter, ref.message_type, ref.originator, ref.dtg) == (
        "D",
        "ACO",
        "MS",
        "071017ZAPR2016",
    )
    assert len(a.missions) == 10
    for i, (m, exp) in enumerate(zip(a.missions, ATO_MISSIONS, strict=True)):
        number, unit, country, pkg, comao, alert, actype, callsign, mode3, route, tgt = exp
        assert m.mission_number == (REV_NUMBERS[i] if rev else number)
        assert (m.unit, m.country, m.service, m.task_grouping) == (
            unit,
            country,
            "F",
            ("UNIT", unit),
        )
        assert m.unit_location == "MONTEREY"
        assert (m.residual_indicator, m.amc_mission_number, m.package_id, m.mission_commander) == (
            "N",
            None,
            pkg,
            "MC",
        )
        assert (m.comao_id, m.primary_mission_type, m.secondary_mission_type) == (
            comao,
            "OCA" if rev else "AI",
            None,
        )
        assert (m.alert_status, m.mission_role) == (alert, "DCA")
        assert (m.departure.name, m.departure.kind, m.recovery.name, m.departure.time) == (
            "KMRY",
            "ICAO",
            "KMRY",
            None,
        )
        [ac] = m.aircraft
        assert (ac.count, ac.type, ac.type_descriptor, ac.callsign, ac.primary_config) == (
            2,
            actype,
            "ACTYP",
            callsign,
            "2HARM",
        )
        assert (ac.iff.mode1, ac.iff.mode2, ac.iff.mode3) == (None, None, mode3)
        assert [p.name for p in m.route] == route
        assert [p.kind for p in m.route] == ["ICAO"] + ["NAME"] * (len(route) - 2) + ["ICAO"]
        [t] = m.targets
        tot, net, nlt, name, tid, cat, dmpi_id, desc, lat, lon, obj = tgt
        ch = REV_TARGET_CHANGES.get(i, {}) if rev else {}
        assert (t.tot, t.net, t.nlt) == (jul(day + tot[2:]), jul(day + net[2:]), jul(day + nlt[2:]))
        assert (t.designator, t.name, t.id, t.category) == (
            "P",
            ch.get("name", name),
            tid,
            ch.get("category", cat),
        )
        assert (t.dmpi_id, t.dmpi_description, t.priority, t.objective) == (
            ch.get("dmpi_id", dmpi_id),
            desc,
            2,
            obj,
        )
        elat, elon = ch.get("dmpi", (lat, lon))
        assert t.dmpi is not None
        assert t.dmpi.lat == pytest.approx(elat, abs=1e-9) and t.dmpi.lon == pytest.approx(
            elon, abs=1e-9
        )
        assert [r.set_id for r in m.raw_sets] == ["AMSNDAT", "MSNACFT", "ROUTE", "GTGTLOC"]
    spins = [hd for hd, _ in a.general_text]
    assert (
        spins[0] == "OPENING REMARKS"
        and spins[-1] == "AIRSPACE CONTROL INFORMATION"
        and len(spins) == 16
    )


@pytest.mark.parametrize(
    ("name", "rev"),
    [("esri_monterey_strike_ato.txt", False), ("esri_monterey_strike_ato_rev47f38e5.txt", True)],
)
def test_esri_ato(name: str, rev: bool) -> None:
    msg, a = load(name)
    assert isinstance(a, AirTaskingOrder)
    check_ato(a, rev=rev)
    sem = sorted({w.rule for w in msg.warnings if w.rule.startswith("ADATP3-SEM")})
    # NLT before NET in missions 02 and 08; Mode 3 codes 8208/8209 are not octal
    assert sem == ["ADATP3-SEM-IFF-OCTAL", "ADATP3-SEM-TGT-WINDOW"]
    b = round_trip(a)
    assert comparable(b) == comparable(a) and kept_sets(b) == kept_sets(a)
    check_ato(b, rev=rev)


def test_esri_ato_is_refused_in_strict_mode() -> None:
    path = corpus_file(ADATP3, "esri_monterey_strike_ato.txt")
    msg = parse(path.read_text(encoding="utf-8"), source=path.name, strict=False)
    with pytest.raises(Exception) as ei:
        decode(msg, strict=True)
    assert getattr(ei.value, "rule", None) in ("ADATP3-SEM-TGT-WINDOW", "ADATP3-SEM-IFF-OCTAL")


# --------------------------------------------------------------------------------------------
# ACO (ICC 2.8.2): 126 ACMs
# --------------------------------------------------------------------------------------------

#: name | ACM type | shape | usages | vertices | EFFLEVEL | APERIOD start-stop (DDHHMM, JUL 2016)
ACO_ROWS = [
    "TRAVIS AFB|ROZ|POLYGON|BDZ|10|FLFL:FL001-FL060|280001-280400,281401-282000,282201-282300",
    "AUSTIN 1 (XA)|ROZ|POLYGON|NFA|45|FLFL:FL105-FL180|280001-280900,281401-282359",
    "AUSTIN 2 (XA)|ROZ|POLYGON|NFA|13|FLFL:FL105-FL180|280001-280100,280801-281200,281601-281959",
    "BISHOP|ROZ|POLYGON|NFA|5|FLFL:FL002-FL180|280200-280600,281600-281900",
    "CHINA|ROZ|POLYGON|BDZ|6|FLFL:FL030-FL180|280001-280800,281601-281959",
    "DESERT|ROZ|POLYGON|UAV|15|FLFL:FL001-FL180|280001-281200",
    "FOOTHILL 1|ROZ|POLYGON|ASCA|4|FLFL:FL002-FL180|280001-280600,281201-281300,281601-282359",
    "GABBS CENTRAL|ROZ|POLYGON|ASCA|5|FLFL:FL001-FL180|281201-281700",
    "GABBS NORTH (XA)|ROZ|POLYGON|NFA|22|FLFL:FL020-FL105|280001-280500,281101-281400,281901-282359",
    "GABBS NORTH (XC)|ROZ|POLYGON|NFA|15|FLFL:FL030-FL180|281600-281900,282100-282300",
    "GLADDEN 1|ROZ|POLYGON|DZ|11|FLFL:FL055-FL180|281001-281700",
    "GOOSE SOUTH|ROZ|POLYGON|FOL|4|FLFL:FL100-FL180|280400-281400",
    "HUNTER LOW A|ROZ|POLYGON|NFA|6|FLFL:FL000-FL250|280301-280700,282001-282359",
    "ISABELLA (XF)|ROZ|POLYGON|NFA|31|FLFL:FL015-FL180|280001-280100,280101-280200,280201-280300",
    "ISABELLA (XG)|ROZ|POLYGON|NFA|23|FLFL:FL015-FL180|280001-280100,280101-280200,280201-280300",
    "ISABELLA (XI)|ROZ|POLYGON|NFA|30|FLFL:FL001-FL048|280001-280100,280101-280200,280201-280300",
    "ISABELLA (XG)|ROZ|POLYGON|NFA|8|FLFL:FL000-FL250|280001-280100,280101-280200,280201-280300",
    "MAXWELL 1|ROZ|POLYGON|DA|20|FLFL:FL110-FL180|280001-280100,280101-280200,280201-280300",
    "MAXWELL 2|ROZ|POLYGON|DA|12|FLFL:FL110-FL180|280001-280500,281101-281400,281901-282359",
    "MAXWELL 3|ROZ|POLYGON|DA|12|FLFL:FL110-FL180|280001-280900,282301-282359",
    "PANAMINT (XA)|ROZ|POLYGON|NFA|45|FLFL:FL002-FL030|280001-280100,280801-281200,281601-281959",
    "PORTERVILLE|ROZ|POLYGON|NFA|4|FLFL:FL020-FL180|280001-280500,281101-281400,281901-282359",
    "QUAIL|ROZ|POLYGON|NFA|5|FLFL:FL100-FL180|280001-280100,280801-281200,281601-281959",
    "RENO|ROZ|POLYGON|LZ|7|FLFL:FL130-FL180|280001-280100,280801-281200,281601-281959",
    "SALINE|ROZ|POLYGON|NFA|5|FLFL:FL002-FL180|280001-280100,280801-281200,281601-281959",
    "SALINE (XA)|ROZ|POLYGON|NFA|31|FLFL:FL003-FL180|280001-280100,280801-281200,281601-281959",
    "SILVER|ROZ|POLYGON|NFA|6|FLFL:FL002-FL070|280001-280100,280801-281200,281601-281959",
    "SILVER SOUTH|ROZ|POLYGON|NFA|3|FLFL:FL002-FL070|280001-280100,280801-281200,281601-281959",
    "TURTLE|ROZ|POLYGON|PZ|6|FLFL:FL110-FL180|280001-280100,280801-281200,281601-281959",
    "BULLION MOUNT(EAST)|ROZ|POLYGON|FOL|10|FLFL:FL001-FL200|280001-280100,280801-281200,281601-281959",
    "BULLION MOUNT(NORTH)|ROZ|POLYGON|FOL|14|FLFL:FL001-FL200|280001-280100,280801-281200,281601-281959",
    "BULLION MOUNT(SOUTH)|ROZ|POLYGON|FOL|8|FLFL:FL001-FL200|280001-280100,280801-281200,281601-281959",
    "BULLION MOUNT (WEST)|ROZ|POLYGON|FOL|6|FLFL:FL001-FL200|280001-280100,280801-281200,281601-281959",
    "CAMP ROBERTS|ROZ|POLYGON|AAR,BDZ,EC|14|FLFL:FL000-FL250|280001-280500,281101-281400,281901-282359",
    "CHINA LAKE|ROZ|POLYGON|BDZ|6|FLFL:FL001-FL200|280001-280100,280801-281200,281601-281959",
    "CHINA LAKE SOUTH|ROZ|POLYGON|BDZ|4|FLFL:FL000-FL300|280001-280100,280801-281200,281601-281959",
    "HUNTER LIGGETT|ROZ|POLYGON|CADA|11|FLFL:FL000-FL250|280001-280100,280801-281200,281601-281959",
    "MUROC LAKE|ROZ|POLYGON|ASCA|15|FLFL:FL001-FL200|280500-281100,281601-281900",
    "VANDENBERG NORTH|ROZ|POLYGON|NFA|11|FLFL:FL001-FL200|280001-280900,281300-281600,282200-282359",
    "VANDENBERG SOUTH|ROZ|POLYGON|NFA|9|FLFL:FL001-FL200|280001-280900,281300-281600,282200-282359",
    "POINT MUGU|ROZ|POLYGON|NFA|8|FLFL:FL000-FL250|280001-280900,282301-282359",
    "TRONA|ROZ|POLYGON|KILLBX|6|FLFL:FL001-FL200|280001-280100,280801-281200,281601-281959",
    "VANDENBERG EAST|ROZ|POLYGON|NFA|7|FLFL:FL055-FL200|280001-280900,281300-281600,282200-282359",
    "VANDENBERG AFB|ROZ|POLYGON|NFA|6|FLFL:FL055-FL200|280001-280900,281300-281600,282200-282359",
    "SAN NICOLAS ISLAND|ROZ|POLYGON|NFA|14|FLFL:FL001-FL350|280001-280900,281300-281600,282200-282359",
    "TWINS PEAKS|ROZ|POLYGON|NFA|41|FLFL:FL001-FL350|280001-280500,281101-281400,281901-282359",
    "LAS VEGAS EAST|ROZ|POLYGON|NFA|6|FLFL:FL000-FL350|280001-280100,280801-281200,281601-281959",
    "LAS VEGAS|ROZ|POLYGON|ASCA|9|FLFL:FL000-FL350|280500-281100,281601-281900",
    "TONOPAH|ROZ|POLYGON|NFA|28|FLFL:FL001-FL200|280001-280100,280801-281200,281601-281959",
    "TONOPAH1|ROZ|POLYGON|NFA|7|FLFL:FL000-FL250|280001-280100,280801-281200,281601-281959",
    "DESERT MOUNTAINS|ROZ|POLYGON|NFA|42|FLFL:FL001-FL350|280001-280500,281101-281400,281901-282359",
    "CARSON SINK|ROZ|POLYGON|NFA|13|FLFL:FL001-FL180|280500-281100,281601-281900",
    "TOOELE|ROZ|POLYGON|NFA|4|FLFL:FL000-FL250|280001-280100,280801-281200,281601-281959",
    "HILL|ROZ|POLYGON|KILLBX|7|FLFL:FL001-FL058|280001-280100,280801-281200,281601-281959",
    "SAN FRANCISCO|ROZ|POLYGON|AAR|9|FLFL:FL001-FL060|280001-280900,281300-281600,282200-282359",
    "SAN FRANCISCO A|ROZ|POLYGON|SCZ|7|FLFL:FL001-FL060|280001-280900,281300-281600,282200-282359",
    "SAN FRANCISCO B|ROZ|POLYGON|SCZ|5|FLFL:FL001-FL002|280001-280900,281300-281600,282200-282359",
    "SAN FRANCISCO C|ROZ|POLYGON|SCZ|8|FLFL:FL001-FL055|280001-280900,281300-281600,282200-282359",
    "POINT MUGU EAST|ROZ|POLYGON|SCZ|18|FLFL:FL001-FL200|280001-280900,281300-281600,282200-282359",
    "SAN DIEGO|ROZ|POLYGON|NFA|7|FLFL:FL001-FL008|280001-280900,281300-281600,282200-282359",
    "POINT REYES|ROZ|POLYGON|NFA|6|FLFL:FL001-FL060|280001-280900,281300-281600,282200-282359",
    "POINT ARGUELLO|ROZ|POLYGON|AOA|10|FLFL:FL001-FL200|280001-280900,281300-281600,282200-282359",
    "SANTA BARBARA|ROZ|POLYGON|AOA|4|FLFL:FL001-FL200|280001-280900,281300-281600,282200-282359",
    "OCEANSIDE|ROZ|POLYGON|ADZ|3|FLFL:FL001-FL200|280001-280900,281300-281600,282200-282359",
    "MISSION BAY|ROZ|POLYGON|ADZ|4|FLFL:FL001-FL200|280001-280900,281300-281600,282200-282359",
    "WHITMORE 1|ROZ|POLYGON|NFA|15|FLFL:FL110-FL180|280001-280500,281101-281400,281901-282359",
    "WHITMORE 2|ROZ|POLYGON|NFA|10|FLFL:FL110-FL180|280500-281100,281601-281900",
    "WHITMORE 3|ROZ|POLYGON|NFA|11|FLFL:FL110-FL180|280500-281100,281601-281900",
    "SAFE LANE|CORRTE|LINE|SL|84|FLFL:FL150-FL200|280001-280500,281101-281400,281901-282359",
    "CIVIL 1|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 2|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 3|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 4|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 5|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 7|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 8|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 9|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 11|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 12|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 13|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 14|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 15|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 16|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 17|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 18|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 19|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 20|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 21|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 22|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 23|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 24|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 25|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 26|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 27|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 28|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 29|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 30|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "CIVIL 31|CORRTE|CORRIDOR|AIRCOR|2|FLFL:FL050-FL100|280001-282359",
    "DESERT (XA)|ADAREA|CIRCLE|BDZ|1|FLFL:FL000-FL300|280001-280500,281101-281400,281901-282359",
    "DESERT (XB)|ADAREA|CIRCLE|BDZ|1|FLFL:FL000-FL300|280500-281100,281601-281900",
    "GABBS CENTRAL (XA)|ADAREA|CIRCLE|BDZ|1|FLFL:FL000-FL300|280500-281100,281601-281900",
    "ISABELLA (XA)|ADAREA|CIRCLE|BDZ|1|FLFL:FL000-FL300|280500-281100,281601-281900",
    "ISABELLA (XB)|ADAREA|CIRCLE|BDZ|1|FLFL:FL000-FL300|280001-280100,280801-281200,281601-281959",
    "ISABELLA (XC)|ADAREA|CIRCLE|BDZ|1|FLFL:FL000-FL300|280001-280900,282301-282359",
    "ISABELLA(XH)|ADAREA|CIRCLE|BDZ|1|FLFL:FL000-FL300|280001-280500,281101-281400,281901-282359",
    "OWENS(XA)|ADAREA|CIRCLE|DA|1|FLFL:FL000-FL300|280001-280100,280801-281200,281601-281959",
    "OWENS (XB)|ADAREA|CIRCLE|BDZ|1|FLFL:FL000-FL300|280500-281100,281601-281900",
    "SILVER NORTH (XA)|ADAREA|CIRCLE|BDZ|1|FLFL:FL000-FL300|280001-280100,280801-281200,281601-281959",
    "FALLON|ADAREA|CIRCLE|DA|1|FLFL:FL000-FL300|280001-280900,282301-282359",
    "ANAHEIM|ADAREA|CIRCLE|DA|1|FLFL:FL000-FL300|280500-281100,281601-281900",
    "ABEL NORTH|ROZ|POLYGON|NFA|9|FLFL:FL001-FL080|280001-280100,280801-281200,281601-281959",
    "ABEL SOUTH|ROZ|POLYGON|NFA|5|FLFL:FL001-FL080|280001-280100,280801-281200,281601-281959",
    "ABEL EAST MOA, CA|ROZ|POLYGON||6|FLFL:FL001-FL080|280001-280100,280801-281200,281601-281959",
    "AUSTIN 1|ROZ|POLYGON|DZ|6|FLFL:FL001-FL080|280500-281100,281601-281900",
    "AUSTIN 2|ROZ|POLYGON|NFA|4|FLFL:FL001-FL080|280001-280500,281101-281400,281901-282359",
    "CARSON|ROZ|POLYGON|NFA|5|FLFL:FL001-FL080|280500-281100,281601-281900",
    "KANE EAST|ROZ|POLYGON|NFA|6|FLFL:FL001-FL080|280001-280100,280801-281200,281601-281959",
    "CAMP PENDLETON|BDZ|POLYGON|NFA|7|FLFL:FL001-FL080|280001-280100,280801-281200,281601-281959",
    "EAST CHOC MOUNT|ROZ|POLYGON|NFA|5|FLFL:FL001-FL080|280001-280100,280801-281200,281601-281959",
    "NORTH CHOC MOUNT|ROZ|POLYGON|NFA|11|FLFL:FL001-FL080|280001-280100,280801-281200,281601-281959",
    "SOUTH CHOC MOUNT|ROZ|POLYGON|NFA|6|FLFL:FL001-FL080|280001-280100,280801-281200,281601-281959",
    "LAS VEGAS WEST|ROZ|POLYGON|KILLBX|18|FLFL:FL001-FL080|280001-280100,280801-281200,281601-281959",
    "TONOPAH|ROZ|POLYGON|NFA|6|FLFL:FL001-FL080|280001-280100,280801-281200,281601-281959",
    "BEAR|CORRTE|CORRIDOR|AIRRTE|2|FLFL:FL100-FL150|280001-282359",
    "TIGER|CORRTE|CORRIDOR|AIRRTE|2|FLFL:FL100-FL150|280001-282359",
    "PUMA|CORRTE|CORRIDOR|AIRRTE|2|FLFL:FL100-FL150|280001-282359",
]

SHAPES = {"POLYGON": Polygon, "CIRCLE": Circle, "CORRIDOR": Corridor, "LINE": Line}


def test_esri_aco() -> None:
    msg, a = load("esri_monterey_strike_aco.txt")
    assert isinstance(a, AirspaceControlOrder)
    h = a.header
    assert (h.identifier, h.originator, h.serial, h.month, h.qualifier) == (
        "ACO",
        "ATOS ACCTEAM",
        "14",
        None,
        "INI",
    )
    assert (
        h.classification is not None
        and h.classification.marking == "NATO UNCLASSIFIED/FOR MONTEREY STRIKE"
    )
    assert (a.area, a.aco_serial, a.datum) == ("MSFEB16", "14", "W84")
    assert h.period_start == jul("280001") and h.period_end == jul("282359")
    assert len(a.airspaces) == len(ACO_ROWS) == 126
    for s, row in zip(a.airspaces, ACO_ROWS, strict=True):
        name, typ, shape, uses, n, eff, periods = row.split("|")
        assert (s.name, s.acm_type, s.shape.value) == (name, typ, shape), row
        assert s.usages == (uses.split(",") if uses else []), row
        assert isinstance(s.geometry, SHAPES[shape]), row
        count = 1 if isinstance(s.geometry, Circle) else len(s.geometry.points)  # type: ignore[union-attr]
        assert count == int(n), row
        lo, hi = eff.split(":")[1].split("-")
        assert s.lower is not None and s.upper is not None
        assert (s.lower.value, s.upper.value) == (float(lo[2:]), float(hi[2:])), row
        assert (s.lower.reference.value, s.upper.reference.value) == ("FL", "FL")
        assert s.efflevel == eff
        want = [(jul(p[:6]), jul(p[7:])) for p in periods.split(",")]
        assert [(w.start, w.end) for w in s.periods] == want, row
        assert all(w.mode == "DISCRETE" for w in s.periods)
    circles = [s for s in a.airspaces if isinstance(s.geometry, Circle)]
    assert sorted({c.geometry.radius_m for c in circles}) == [
        5550.0,
        10550.0,
        15550.0,
        25550.0,
        35550.0,
    ]  # type: ignore[union-attr]
    corridors = {s.geometry.width_m for s in a.airspaces if isinstance(s.geometry, Corridor)}  # type: ignore[union-attr]
    assert corridors == {5500.0, 15000.0, 20000.0}
    line = next(s for s in a.airspaces if s.shape.value == "LINE")
    assert line.geometry.width_m == 10000.0  # type: ignore[union-attr]
    first = a.airspaces[0].geometry.points[0]  # type: ignore[union-attr]
    assert first.lat == pytest.approx(38 + 31 / 60 + 15 / 3600) and first.lon == pytest.approx(
        -(121 + 44 / 60 + 34 / 3600)
    )
    sem = {
        w.rule
        for w in msg.warnings
        if w.rule.startswith("ADATP3-SEM") or w.rule.startswith("position")
    }
    assert sem == {
        "position-range",  # 60 seconds
        "ADATP3-SEM-JOINED-POINTS",
        "ADATP3-SEM-ACMID-SHAPE-JOINED",
        "ADATP3-SEM-ACMID-INLINE-GEOMETRY",
        "ADATP3-SEM-ACMID-USAGE",
        "ADATP3-SEM-EMPTY-POINT",
    }
    b = round_trip(a)
    assert comparable(b) == comparable(a) and kept_sets(b) == kept_sets(a)


def test_esri_aco_is_refused_in_strict_mode() -> None:
    path = corpus_file(ADATP3, "esri_monterey_strike_aco.txt")
    msg = parse(path.read_text(encoding="utf-8"), source=path.name, strict=False)
    with pytest.raises(Exception) as ei:
        decode(msg, strict=True)
    assert getattr(ei.value, "line", None) is not None and getattr(ei.value, "rule", None)
