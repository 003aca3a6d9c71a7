"""Catalogue validation: set order, occurrence, segments, field rules, dialects, strict mode."""

from __future__ import annotations

import pytest

from gateway.adatp3 import parse
from gateway.adatp3.validate import validate
from gateway.errors import ValidationError

ATO_OLD = """\
EXER/BLUE FLAG 26//
MSGID/ATO/CAOC1/12/DEC/INI//
AKNLDG/YES//
TIMEFRAM/FROM:130600ZDEC2026/TO:140559ZDEC2026//
HEADING/TASKING//
TSKCNTRY/NL//
SVCTASK/F//
TASKUNIT/306SQN/ICAO:EHVK//
AMSNDAT/N/A1001/-/-/-/ISR/-/-/DEPLOC:EHVK/130800ZDEC/ARRLOC:EHVK/
131600ZDEC//
MSNACFT/1/OTHAC:MQ9/REAPER11/EO//
AMSNLOC/130900ZDEC/131500ZDEC/ORBIT1/180/1/LATM:5210N00530E//
AMSNDAT/N/A1002/-/-/-/ISR//
MSNACFT/1/OTHAC:MQ9/REAPER12/EO//
GTGTLOC/P/TOT:131000ZDEC//
SVCTASK/A//
TASKUNIT/11AMB//
AMSNDAT/N/A2001/-/-/-/ISR//
MSNACFT/1/OTHAC:RQ11/RAVEN1//
AMSNLOC/130900ZDEC/131500ZDEC/ORBIT2/5/1//
GENTEXT/GENERAL SPINS INFORMATION/NONE//
"""

ATO_NEW = """\
OPER/SABRE//
MSGID/ATO/CAOC2/3/DEC/INI//
PERIOD/FROM:130600ZDEC2026/TO:140559ZDEC2026//
TSKGRPG/UNIT/NLF0001//
TASKUNIT/NL/F/UIC:NLF0001/VOLKEL/-//
AMSNDAT/N/B2001/-/-/-/CAS/-/-/DEPLOC:EHVK/-/ARRLOC:EHVK/-//
MSNACFT/2/ACTYP:F35A/VIPER21/GBU12//
5REFUEL
/RCVR/NO
/VIPER21/2//
GTGTLOC/P/TOT:131000ZDEC//
"""

ACO = """\
EXER/BLUE FLAG 26//
MSGID/ACO/CAOC1/7/DEC/INI//
ACOID/BF26/13A//
GEODATUM/W84//
PERIOD/130600ZDEC2026/140559ZDEC2026//
NARR/------//
ACMID/ACM:ROZ/NAME:ORBIT ONE/POLYGON/USE:UAV//
POLYGON/LATS:520000N0050000E/LATS:521000N0050000E/
LATS:521000N0051000E//
EFFLEVEL/FLFL:FL010-FL120//
APERIOD/DISCRETE/130600ZDEC/131800ZDEC//
ACMID/ACM:CORRTE/NAME:TRANSIT/CORRIDOR/USE:AIRCOR/USE:UAV//
CORRIDOR/5KM/LATM:5200N00500E/LATM:5230N00530E//
EFFLEVEL/BRRA:GL-050AMSL//
"""

ACO_NEW = """\
OPER/SABRE//
MSGID/ACO/CAOC2/8/DEC/INI//
ACOID/SABRE/13B//
GEODATUM/WGS84//
PERIOD/130600ZDEC2026/140559ZDEC2026//
CMSTAT/ADD//
CMID/ACM:ROZ/NAME:ORBIT TWO/CIRCLE/USE:UA//
CIRCLE/LATM:5200N00500E/10KM//
EFFLEVEL/RARA:000AGL-030AGL//
PERIOD/130600ZDEC/131800ZDEC//
RPERIOD/DAILY//
"""


def _rules(text: str, **kw: object) -> list[str]:
    return [w.rule for w in validate(parse(text), **kw)]  # type: ignore[arg-type]


def test_valid_messages_of_both_generations() -> None:
    assert _rules(ATO_OLD) == []
    assert _rules(ATO_NEW) == []
    assert _rules(ACO) == []
    assert _rules(ACO_NEW, dialect="usmtf") == []
    for text in (ATO_OLD, ATO_NEW, ACO):
        assert validate(parse(text), strict=True) == []


def test_dialect_code_lists() -> None:
    # WGS84 and usage UA are USMTF codes, not NATO/ICC ones
    got = validate(parse(ACO_NEW), dialect="nato")
    assert [(w.rule, w.set_id, w.field) for w in got] == [
        ("ADATP3-FIELD-CODE", "GEODATUM", 1),
        ("ADATP3-FIELD-CODE", "CMID", 4),
    ]
    assert _rules(ACO_NEW, dialect="any") == []
    with pytest.raises(ValidationError) as exc:
        validate(parse(ACO), dialect="nope")
    assert exc.value.rule == "ADATP3-DIALECT"


def test_missing_mandatory_set_is_located() -> None:
    text = ATO_NEW.replace("PERIOD/FROM:130600ZDEC2026/TO:140559ZDEC2026//\n", "")
    got = validate(parse(text, source="a.ato"))
    assert [w.rule for w in got] == ["ADATP3-SET-MISSING"]
    assert "TIMEFRAM|PERIOD" in got[0].message
    assert (got[0].line, got[0].set_id) == (3, "TIMEFRAM|PERIOD")  # at TSKGRPG


def test_mission_needs_aircraft_and_location() -> None:
    text = ATO_NEW.replace("MSNACFT/2/ACTYP:F35A/VIPER21/GBU12//\n", "")
    got = validate(parse(text))
    assert [w.rule for w in got] == ["ADATP3-SET-MISSING"]
    assert "MSNACFT" in got[0].message
    text = ATO_NEW.replace("GTGTLOC/P/TOT:131000ZDEC//\n", "")
    got = validate(parse(text))
    assert [w.rule for w in got] == ["ADATP3-SET-MISSING"] and "GTGTLOC" in got[0].message


def test_order_repeat_and_unknown_sets() -> None:
    swapped = ACO.replace(
        "EFFLEVEL/FLFL:FL010-FL120//\nAPERIOD/DISCRETE/130600ZDEC/131800ZDEC//\n",
        "APERIOD/DISCRETE/130600ZDEC/131800ZDEC//\nEFFLEVEL/FLFL:FL010-FL120//\n",
    )
    got = validate(parse(swapped))
    assert {w.rule for w in got} >= {"ADATP3-SET-ORDER"}
    assert any(w.set_id == "EFFLEVEL" and w.line == 11 for w in got if w.rule == "ADATP3-SET-ORDER")
    twice = ACO.replace("ACOID/BF26/13A//\n", "ACOID/BF26/13A//\nACOID/BF26/13A//\n")
    assert "ADATP3-SET-REPEAT" in _rules(twice)
    unknown = ATO_NEW + "ZZTOP/1//\n"
    got = validate(parse(unknown))
    assert [(w.rule, w.set_id, w.line) for w in got] == [("ADATP3-SET-UNKNOWN", "ZZTOP", 12)]


def test_open_messages_tolerate_other_sets() -> None:
    misrep = "EXER/X//\nMSGID/MISREP/UCS1/4/DEC//\nMISNINFO/A1001//\nNEWSET/1//\n"
    assert _rules(misrep) == []
    generic = "MSGID/PRESENCE/UCS1//\nWHATEVER/1//\n"
    assert _rules(generic) == []
    assert _rules("EXER/X//\nREF/A/MSG/X//\n") == ["ADATP3-SET-MISSING"]  # no MSGID


def test_unknown_message_identifier() -> None:
    got = validate(parse("MSGID/NOTAMSG/X//\n"))
    assert [w.rule for w in got] == ["ADATP3-MESSAGE-UNKNOWN"]
    with pytest.raises(ValidationError) as exc:
        validate(parse("MSGID/NOTAMSG/X//\n", source="u.txt"), strict=True)
    assert (exc.value.source, exc.value.line, exc.value.column) == ("u.txt", 1, 7)
    assert exc.value.set_id == "MSGID" and exc.value.field == 1


def test_field_rules() -> None:
    text = ACO.replace(
        "ACMID/ACM:ROZ/NAME:ORBIT ONE/POLYGON/USE:UAV//", "ACMID/ACM:XYZ/ORBIT/BLOB/USE:UAV//"
    )
    got = validate(parse(text))
    assert [(w.rule, w.field) for w in got] == [
        ("ADATP3-FIELD-CODE", 1),
        ("ADATP3-FIELD-DESCRIPTOR", 2),
        ("ADATP3-FIELD-CODE", 3),
    ]
    assert got[0].line == 7 and got[0].column == 7
    bad = ACO.replace("MSGID/ACO/CAOC1/7/DEC/INI//", "MSGID/ACO/CAOC1/7/DEC/INI/X1/EXTRA//")
    assert [(w.rule, w.field) for w in validate(parse(bad))] == [
        ("ADATP3-FIELD-CLASS", 6),
        ("ADATP3-FIELD-COUNT", 7),
    ]
    missing = ACO.replace("EFFLEVEL/BRRA:GL-050AMSL//", "EFFLEVEL/-//")
    got = validate(parse(missing))
    assert [(w.rule, w.set_id, w.field) for w in got] == [("ADATP3-FIELD-MISSING", "EFFLEVEL", 1)]
    long = ACO.replace("ACOID/BF26/13A//", "ACOID/COBRA GOLD AO/13A//")
    assert _rules(long) == ["ADATP3-FIELD-LENGTH"]


def test_strict_raises_with_every_problem_and_lenient_records_once() -> None:
    text = ACO.replace("GEODATUM/W84//", "GEODATUM/WGS84//").replace("USE:UAV//", "USE:ZZZ//")
    msg = parse(text, source="x.aco")
    with pytest.raises(ValidationError) as exc:
        validate(msg, strict=True)
    err = exc.value
    assert (err.rule, err.line, err.set_id, err.field) == ("ADATP3-FIELD-CODE", 4, "GEODATUM", 1)
    assert len(err.problems) == 3  # type: ignore[attr-defined]
    assert str(err).startswith("x.aco:4:10: [GEODATUM/field 1]")
    assert msg.warnings == []
    first = validate(msg)
    validate(msg)
    assert len(first) == 3 and msg.warnings == first


def test_gentext_headings_per_message() -> None:
    ok = ATO_NEW + "GENTEXT/TANKER PROCEDURES/NONE//\n"
    assert _rules(ok) == []
    bad = ATO_NEW + "GENTEXT/MY OWN SECTION/NONE//\n"
    got = validate(parse(bad))
    assert [(w.rule, w.set_id, w.field, w.line) for w in got] == [
        ("ADATP3-GENTEXT-HEADING", "GENTEXT", 1, 12)
    ]
    # open messages (NATO layout unknown) take any heading
    assert _rules("EXER/X//\nMSGID/MISREP/U//\nGENTEXT/ANYTHING/TEXT//\n") == []
