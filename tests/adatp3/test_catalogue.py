"""The message catalogue as data: Attachment B2-2, set structures, code lists per dialect."""

from __future__ import annotations

import pytest

from gateway.adatp3.catalogue import Group, Ref, load_catalogue, parse_structure, structure_ids
from gateway.errors import ValidationError

MODELLED = ("ATO", "ACO", "ACMREQ", "AIRTASK", "MISREP", "MSGCORRCANX", "SYS.RRM", "RESPONSE")


def test_every_b2_2_message_is_known() -> None:
    cat = load_catalogue()
    b22 = [m for m in cat.messages.values() if m.in_b2_2]
    assert len(b22) == 104
    assert len({m.index_ref for m in b22}) == 104
    for m in b22:
        assert m.direction in ("Tx", "Rx", "Tx/Rx"), m
        # the row of Attachment B2-2 in the seed (L18317-L18845)
        assert m.seed_line is not None and 18317 <= m.seed_line <= 18845, m
        assert m.name and m.purpose
        assert m.loi is None or set(m.loi) <= {1, 2, 3, 4, 5}


@pytest.mark.parametrize(
    ("ident", "direction", "loi", "line"),
    [
        ("ATO", "Rx", (2, 3, 4, 5), 18478),  # seed L18478 "F058 ATO ... 2,3,4,5 ... (Rx)"
        ("ACO", "Rx", (4, 5), 18453),
        ("MISREP", "Tx/Rx", (2, 3, 4, 5), 18462),
        ("RESPONSE", "Tx", (4, 5), 18474),
        ("SYS.RRM", "Tx/Rx", (1, 2, 3, 4, 5), 18417),
        ("PRESENCE", "Tx", None, None),
    ],
)
def test_seed_rows(
    ident: str, direction: str, loi: tuple[int, ...] | None, line: int | None
) -> None:
    m = load_catalogue().message(ident)
    assert m is not None
    assert (m.direction, m.loi) == (direction, loi)
    if line is not None:
        assert m.seed_line == line


def test_modelled_messages_have_structures_and_others_are_generic() -> None:
    cat = load_catalogue()
    for ident in MODELLED:
        m = cat.message(ident)
        assert m is not None and m.structure, ident
        assert "MSGID" in structure_ids(m.structure)
    generic = cat.structure_for("PRESENCE")
    assert generic is not None and generic.identifier == "*" and generic.open
    assert cat.structure_for("NO SUCH") is generic
    assert cat.message("optask   link") is not None  # case and blanks as in MSGID


def test_both_generations_in_structures() -> None:
    cat = load_catalogue()
    ato = structure_ids(cat.message("ATO").structure)
    assert {"TIMEFRAM", "PERIOD", "TSKCNTRY", "SVCTASK", "TSKGRPG", "TASKUNIT"} <= ato
    aco = structure_ids(cat.message("ACO").structure)
    assert {"ACMID", "CMID", "APERIOD", "PERIOD", "RPERIOD", "ACMSTAT", "CMSTAT"} <= aco


def test_segments_nest() -> None:
    ato = load_catalogue().message("ATO").structure
    country = next(i for i in ato if isinstance(i, Group) and i.name == "country")
    service = next(i for i in country.items if isinstance(i, Group))
    unit = next(i for i in service.items if isinstance(i, Group))
    assert (country.repeat, service.name, unit.name) == (True, "service", "unit")
    assert isinstance(unit.items[0], Ref) and unit.items[0].ids == {"TASKUNIT"}


def test_code_lists_per_dialect() -> None:
    cat = load_catalogue()
    assert "W84" in cat.code_list("datums", "nato")
    assert "WGS84" not in cat.code_list("datums", "nato")
    assert "WGS84" in cat.code_list("datums", "usmtf")
    assert {"W84", "WGS84"} <= cat.code_list("datums", "any")
    assert "ROZ" in cat.code_list("acm_types", "nato") and "HIDACZ" not in cat.code_list(
        "acm_types", "nato"
    )
    assert "UAV" in cat.code_list("acm_usages", "nato")
    assert cat.code_list("months", "usmtf") == cat.code_list("months", "nato")
    with pytest.raises(ValidationError) as exc:
        cat.code_list("datums", "klingon")
    assert exc.value.rule == "ADATP3-DIALECT"


def test_configurable_catalogue(tmp_path) -> None:  # type: ignore[no-untyped-def]
    cat = load_catalogue({"codes": {"datums": {"nato": ["W84", "EUR50"]}}})
    assert "EUR50" in cat.code_list("datums", "nato")
    assert "EUR50" not in load_catalogue().code_list("datums", "nato")
    f = tmp_path / "cat.json"
    f.write_text('{"dialects": {"mine": "test"}, "codes": {"datums": {"mine": ["X1"]}}}')
    mine = load_catalogue(f)
    assert mine.code_list("datums", "mine") == {"X1"}
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValidationError) as exc:
        load_catalogue(bad)
    assert exc.value.rule == "ADATP3-CATALOGUE"
    with pytest.raises(ValidationError):
        load_catalogue({"messages": {"ATO": {"structure": "MSGID {x: A"}}})


def test_structure_notation() -> None:
    items = parse_structure("A B? C* D+ E% F|G {s: H I*}* {~: J K}? <S>", {"S": "{t~: L M+}"})
    a, b, c, d, e, fg, s, anon, t = items
    assert isinstance(a, Ref) and (a.occ, a.repeat) == ("M", False)
    assert (b.occ, c.occ, c.repeat, d.occ, d.repeat, e.occ) == ("O", "O", True, "M", True, "C")
    assert fg.ids == {"F", "G"}
    assert isinstance(s, Group) and s.name == "s" and s.repeat and not s.unordered
    assert isinstance(anon, Group) and anon.name is None and anon.unordered
    assert isinstance(t, Group) and t.name == "t" and t.unordered
    for bad in ("{s: A", "A }", "a b", "{: A}", "<NOPE>"):
        with pytest.raises(ValueError):
            parse_structure(bad)
