"""The shipped schemas: the repaired custom-tag schema, the stub content, the core reconstruction."""

from __future__ import annotations

from pathlib import Path

import pytest
from lxml import etree

from gateway.crd import NS, SCHEMA_VERSION
from gateway.crd.validate import (
    core_schema,
    custom_schema,
    printed_custom_schema,
    schema_path,
    validate_string,
)

NOTES_XSD = Path(__file__).resolve().parents[3] / "shared" / "notes" / "uas_custom_tags.xsd"


def _uav(body: str) -> etree._Element:
    return etree.fromstring(f"<UAV>{body}</UAV>")


def test_printed_schema_compiles_with_its_three_roots() -> None:
    s = printed_custom_schema()
    assert set(s.elements) == {"UAS_Custom", "ACTM", "UAV"}
    assert s.target_namespace == ""


def test_stub_types_need_the_core_content() -> None:
    doc = _uav("<COLLECTION_INTENT><ID>1</ID></COLLECTION_INTENT>")
    # As printed, ID_TYPE is an empty complex type: "1" is refused ...
    assert list(printed_custom_schema().iter_errors(doc))
    # ... with the project's stub content it is an identifier 0..2147483647.
    assert list(custom_schema().iter_errors(doc)) == []
    assert list(
        custom_schema().iter_errors(_uav("<COLLECTION_INTENT><ID>-1</ID></COLLECTION_INTENT>"))
    )
    pos = '<COLLECTION_INTENT><ID>2</ID><PATTERN><REF_1 LAT="52" LON="5"/></PATTERN></COLLECTION_INTENT>'
    assert list(custom_schema().iter_errors(_uav(pos))) == []
    assert list(custom_schema().iter_errors(_uav(pos.replace('LAT="52"', 'LAT="95"'))))


@pytest.mark.parametrize(
    ("light", "ok"),
    [
        ("NAV", True),
        ("STROBE_IR", True),
        ("LANDING", True),
        ("LANDING_IR", True),
        ("ANTI_COLLISION", False),
    ],
)
def test_lights_enumeration_after_review(light: str, ok: bool) -> None:
    errors = list(custom_schema().iter_errors(_uav(f'<LIGHTS_INTENT mode="ON" type="{light}"/>')))
    assert (errors == []) is ok


def test_printed_strictness_kept() -> None:
    # REQ_LOOPS printed without minOccurs: required (seed L21108).
    assert list(
        custom_schema().iter_errors(
            _uav("<LOITER_INTENT><LOITER_TYPE>CIRCLE</LOITER_TYPE></LOITER_INTENT>")
        )
    )
    # The fixed unit words of the printed schema stay valid values of UNITS_TYPE.
    ok = '<LOITER_INTENT><LOITER_WIDTH UNITS="FEET">10</LOITER_WIDTH><REQ_LOOPS>1</REQ_LOOPS></LOITER_INTENT>'
    assert list(custom_schema().iter_errors(_uav(ok))) == []


def test_core_reconstruction_is_labelled() -> None:
    s = core_schema()
    assert s.target_namespace == NS
    assert "reconstruction" in NS
    root = etree.parse(str(schema_path("crd_core.xsd"))).getroot()
    assert root.get("version") == SCHEMA_VERSION
    text = schema_path("crd_core.xsd").read_text()
    assert "NOT THE CRD ICD 2.0.2.0" in text
    names = {
        "CRD",
        "MISSION",
        "VEHICLE",
        "ROUTE",
        "PATH",
        "TRANSITION",
        "STATE",
        "INTENT",
        "ADDITIONAL_POINT",
    }
    assert names <= set(s.elements)
    state = s.elements["STATE"].type
    assert {"ROUTE_POINT", "ALTITUDE", "TRANSITION"} <= {
        e.local_name for e in state.content.iter_elements()
    }


def test_foreign_namespace_content_in_custom_tags_is_rejected_by_the_schema() -> None:
    xml = f"""<c:CRD xmlns:c="{NS}" VERSION="1"><c:MISSION ID="m"><c:VEHICLE><c:INTENT><UAV>
      <LIGHTS_INTENT mode="BRIGHT" type="NAV"/></UAV></c:INTENT></c:VEHICLE></c:MISSION></c:CRD>"""
    errors = validate_string(xml, source="l.crd")
    assert len(errors) == 1
    assert errors[0].line == 2 and "uas_custom_tags.xsd" in str(errors[0].rule)


def test_shipped_custom_schema_differs_from_the_notes_only_by_the_review() -> None:
    if not NOTES_XSD.is_file():
        pytest.skip("../shared/notes/uas_custom_tags.xsd is absent")
    parser = etree.XMLParser(remove_comments=True, remove_blank_text=True)

    def canon(p: Path) -> list[str]:
        root = etree.parse(str(p), parser).getroot()
        return [etree.tostring(e).decode() for e in root.iter() if e.get("value") is not None]

    shipped, notes = canon(schema_path("uas_custom_tags.xsd")), canon(NOTES_XSD)
    extra = [v for v in shipped if v not in notes]
    assert len(extra) == 1 and 'value="LANDING_IR"' in extra[0]
    assert all(v in shipped for v in notes)
    shipped_names = etree.parse(str(schema_path("uas_custom_tags.xsd")), parser).getroot()
    notes_names = etree.parse(str(NOTES_XSD), parser).getroot()
    assert [e.get("name") for e in shipped_names.iter() if e.get("name")] == [
        e.get("name") for e in notes_names.iter() if e.get("name")
    ]
