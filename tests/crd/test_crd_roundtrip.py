"""CRD reader/writer: round trips, canonical output, schema validity of every export."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import pytest
from crd_strategies import plans
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree

from gateway.crd import NS, actm_problems, dump_string, load_string
from gateway.crd._xml import parse
from gateway.crd.validate import validate_custom_parts, validate_string
from gateway.errors import GatewayError, ValidationError
from gateway.model.classification import Classification, Level
from gateway.model.geo import GeoPoint
from gateway.model.plan import (
    AirframeAction,
    AirframeFunction,
    AirframeState,
    CollectionRequirement,
    CollectionTask,
    Loiter,
    LoiterType,
    MissionPlan,
    PayloadAction,
    Route,
    RouteType,
    SensorPointingMode,
    TargetData,
    TaskingTrace,
    Waypoint,
)

ROOT = Path(__file__).resolve().parents[2]
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _plan() -> MissionPlan:
    cls = Classification(
        level=Level.SECRET, marking="NATO SECRET", system="NATO", releasable_to=["USA"]
    )
    wp1 = Waypoint(
        number=1,
        position=GeoPoint(lat=52.0, lon=5.0),
        altitude_m=300.0,
        speed_mps=25.0,
        loiter=Loiter(type=LoiterType.RACETRACK, radius_m=500.0, length_m=2000.0, loops=2),
        payload_actions=[
            PayloadAction(
                pointing_mode=SensorPointingMode.LAT_LONG_SLAVED,
                starepoint=GeoPoint(lat=52.01, lon=5.01),
                fov_h_deg=10.5,
                payload="EO_IR_1",
            )
        ],
        airframe_actions=[
            AirframeAction(function=AirframeFunction.STROBE_LIGHTS, state=AirframeState.TURN_ON)
        ],
    )
    wp2 = Waypoint(number=2, position=GeoPoint(lat=52.1, lon=5.2), altitude_m=310.0)
    trace = TaskingTrace(
        mission_number="AB05122026",
        mission_identifier="4501A",
        project_code="AB",
        classification=cls,
        requirements=[
            CollectionRequirement(
                requirement_id="REQ1",
                priority=1,
                control_date=datetime(2026, 5, 1, tzinfo=UTC),
                tasks=[
                    CollectionTask(
                        task_id="T1",
                        priority=1,
                        eei_ids=["EEI_1"],
                        target=TargetData(kind="POINT", name="BRIDGE", be_number="0123456789"),
                    )
                ],
            )
        ],
    )
    return MissionPlan(
        plan_id="P1",
        routes=[Route(route_id="F", type=RouteType.FLIGHT, waypoints=[wp1, wp2])],
        tasking=trace,
        classification=cls,
    )


def test_known_plan_round_trip_and_custom_tags() -> None:
    plan = _plan()
    xml = dump_string(plan)
    root = parse(xml)
    assert root.tag == f"{{{NS}}}CRD"
    # The custom tags are where docs/crd.md says: ACTM under MISSION, UAV under INTENT.
    assert root.find(f"{{{NS}}}MISSION/ACTM") is not None
    uav = root.find(f".//{{{NS}}}STATE/{{{NS}}}INTENT/UAV")
    assert uav is not None
    kinds = [c.tag for c in uav]
    assert kinds == ["COLLECTION_INTENT", "LIGHTS_INTENT", "LOITER_INTENT"]
    assert uav.find("LIGHTS_INTENT").get("type") == "STROBE"
    assert uav.findtext("COLLECTION_INTENT/PAYLOAD_SETTINGS/POINTER_MODE") == "POSITION_SLAVED"
    assert uav.findtext("LOITER_INTENT/REQ_LOOPS") == "2"
    assert validate_string(xml) == []
    assert load_string(xml) == plan


def test_incomplete_tasking_is_kept_in_the_core_only() -> None:
    plan = _plan()
    assert plan.tasking is not None
    plan.tasking.mission_number = "4501A"  # an ATO number: not an ACTM MissionNumber
    problems = actm_problems(plan.tasking)
    assert any("MissionNumber" in p for p in problems)
    xml = dump_string(plan)
    root = parse(xml)
    assert root.find(f"{{{NS}}}MISSION/ACTM") is None
    assert root.find(f"{{{NS}}}MISSION/{{{NS}}}TASKING_TRACE") is not None
    assert validate_string(xml) == []
    assert load_string(xml) == plan


@SETTINGS
@given(plans())
def test_generated_plans_round_trip_byte_identical_and_valid(plan: MissionPlan) -> None:
    xml = dump_string(plan)
    again = load_string(xml)
    assert again == plan  # model -> export -> import
    assert dump_string(again) == xml  # export -> import -> export, byte for byte
    # Every export validates: the core reconstruction and, through it, the custom tags.
    assert validate_string(xml) == []
    root = parse(xml)
    assert validate_custom_parts(root) == []


@settings(max_examples=15, deadline=None)
@given(plans())
def test_custom_parts_validate_against_repaired_schema_as_a_uas_custom_document(
    plan: MissionPlan,
) -> None:
    """Each exported UAV part, wrapped in the schema's own root with the exported ACTM (when
    there is one), is a valid UAS_Custom document under the repaired custom-tag schema."""
    from gateway.crd.validate import custom_schema

    root = parse(dump_string(plan))
    actm = root.find(f"{{{NS}}}MISSION/ACTM")
    for uav in root.iter("UAV"):
        if actm is None:
            errors = list(custom_schema().iter_errors(uav))
        else:
            doc = etree.Element("UAS_Custom")
            copy = etree.fromstring(etree.tostring(actm))
            for e in copy.iter("EEI_ID"):  # IDREFs resolve to core EEI elements in a CRD
                e.getparent().remove(e)
            doc.append(copy)
            doc.append(etree.fromstring(etree.tostring(uav)))
            errors = list(custom_schema().iter_errors(doc))
        assert errors == []


def test_import_export_import_from_foreign_custom_tags() -> None:
    """A file written by another system (custom tags only, no core actions) maps onto the model
    and survives a second trip unchanged."""
    xml = f"""<?xml version="1.0"?>
<crd:CRD xmlns:crd="{NS}" VERSION="1" xmlns:o="urn:other">
 <crd:MISSION ID="X">
  <o:early/>
  <crd:VEHICLE><o:fuel>80</o:fuel></crd:VEHICLE>
  <crd:ROUTE ID="r" TYPE="CONTINGENCY_A"><crd:PATH>
   <crd:STATE NUMBER="7">
    <crd:ROUTE_POINT LAT="10" LON="20"/>
    <crd:ALTITUDE UNITS="feet" REFERENCE="MSL">1000</crd:ALTITUDE>
    <crd:SPEED UNITS="knots">100</crd:SPEED>
    <crd:INTENT><UAV>
      <COLLECTION_INTENT><ID>4</ID><PAYLOAD_LIST>EO</PAYLOAD_LIST>
        <PAYLOAD_SETTINGS><ANGLE_AZ>45.5</ANGLE_AZ><ANGLE_REL>BODY</ANGLE_REL></PAYLOAD_SETTINGS>
      </COLLECTION_INTENT>
      <COLLECTION_INTENT><ID>5</ID><PATTERN><PATTERN_TYPE>SPIRAL</PATTERN_TYPE></PATTERN></COLLECTION_INTENT>
      <LIGHTS_INTENT mode="OFF" type="NVD"/>
      <LOITER_INTENT><LOITER_TYPE>FAA_HOLD</LOITER_TYPE><LOITER_WIDTH UNITS="FEET">1000</LOITER_WIDTH><REQ_LOOPS>4</REQ_LOOPS></LOITER_INTENT>
      <IFF_INTENT><MODE3_CODE>7000</MODE3_CODE></IFF_INTENT>
    </UAV></crd:INTENT>
    <o:extra a="1"><o:deep>text</o:deep></o:extra>
    <crd:TRANSITION TURN="FLYOVER"><o:inside/></crd:TRANSITION>
   </crd:STATE>
  </crd:PATH></crd:ROUTE>
  <o:missionNote>keep me</o:missionNote>
 </crd:MISSION>
</crd:CRD>"""
    plan = load_string(xml, source="foreign.crd")
    wp = plan.routes[0].waypoints[0]
    assert plan.routes[0].type is RouteType.CONTINGENCY_A
    assert wp.altitude_m == pytest.approx(304.8)
    assert wp.speed_mps == pytest.approx(100 * 1852 / 3600)
    assert [pa.payload for pa in wp.payload_actions] == ["EO"]
    assert wp.payload_actions[0].azimuth_deg == 45.5
    assert wp.airframe_actions == [
        AirframeAction(function=AirframeFunction.NVD_COMPATIBLE, state=AirframeState.TURN_OFF)
    ]
    assert wp.loiter is not None and wp.loiter.crd_type == "FAA_HOLD" and wp.loiter.loops == 4
    assert wp.loiter.radius_m == pytest.approx(304.8)
    assert [i.kind for i in wp.intents] == ["COLLECTION_INTENT", "IFF_INTENT"]  # SPIRAL kept
    assert any("o:extra" in text or "extra" in text for _, text in wp.extensions)
    assert any("keep me" in text for _, text in plan.extensions)
    out = dump_string(plan)
    assert "keep me" in out and "<o:deep>text</o:deep>" in out
    assert load_string(out) == plan
    assert dump_string(load_string(out)) == out
    assert validate_string(out) == []


def test_nested_transitions_flatten_on_request() -> None:
    xml = f"""<crd:CRD xmlns:crd="{NS}" VERSION="1"><crd:MISSION ID="N">
 <crd:ROUTE ID="r" TYPE="FLIGHT"><crd:PATH>
  <crd:STATE NUMBER="1"><crd:ROUTE_POINT LAT="0" LON="0"/><crd:ALTITUDE UNITS="meters" REFERENCE="AGL">100</crd:ALTITUDE>
   <crd:TRANSITION TURN="FLYOVER" NEXT="2"><crd:PATH>
    <crd:STATE NUMBER="11"><crd:ROUTE_POINT LAT="0.1" LON="0"/><crd:ALTITUDE UNITS="meters" REFERENCE="AGL">100</crd:ALTITUDE>
     <crd:TRANSITION><crd:PATH>
      <crd:STATE NUMBER="111"><crd:ROUTE_POINT LAT="0.15" LON="0"/><crd:ALTITUDE UNITS="meters" REFERENCE="AGL">100</crd:ALTITUDE></crd:STATE>
     </crd:PATH></crd:TRANSITION>
    </crd:STATE>
    <crd:STATE NUMBER="12"><crd:ROUTE_POINT LAT="0.2" LON="0"/><crd:ALTITUDE UNITS="meters" REFERENCE="AGL">100</crd:ALTITUDE></crd:STATE>
   </crd:PATH></crd:TRANSITION>
  </crd:STATE>
  <crd:STATE NUMBER="2"><crd:ROUTE_POINT LAT="1" LON="0"/><crd:ALTITUDE UNITS="meters" REFERENCE="AGL">100</crd:ALTITUDE></crd:STATE>
 </crd:PATH></crd:ROUTE></crd:MISSION></crd:CRD>"""
    kept = load_string(xml)
    assert [w.number for w in kept.waypoints()] == [1, 2]
    assert kept.waypoints()[0].next_waypoint == 2
    assert validate_string(dump_string(kept)) == []
    assert load_string(dump_string(kept)) == kept  # nested path survives verbatim
    flat = load_string(xml, flatten_transitions=True)
    assert [w.number for w in flat.waypoints()] == [1, 11, 111, 12, 2]
    assert flat.waypoints()[0].next_waypoint is None
    assert flat.waypoints()[3].next_waypoint == 2  # the last nested state goes to NEXT
    assert load_string(dump_string(flat)) == flat


@pytest.mark.parametrize(
    ("mutation", "field", "rule"),
    [
        (('NUMBER="2"', 'NUMBER="1"'), "NUMBER", "crd-unique-waypoint-number"),
        (('LAT="52.1"', 'LAT="north"'), "LAT", "xs:double"),
        (('TYPE="FLIGHT"', 'TYPE="CRUISE"'), "TYPE", "enumeration"),
        (('REFERENCE="WGS84">310.0', 'REFERENCE="WGS84">high'), "ALTITUDE", "xs:double"),
    ],
)
def test_bad_values_raise_validation_error_with_line(
    mutation: tuple[str, str], field: str, rule: str
) -> None:
    xml = dump_string(_plan())
    bad = xml.replace(*mutation, 1) if mutation[0] != 'NUMBER="2"' else xml.replace(*mutation)
    assert bad != xml
    with pytest.raises(ValidationError) as info:
        load_string(bad, source="bad.crd")
    err = info.value
    assert err.source == "bad.crd" and err.line is not None and err.line > 1
    assert err.field == field and err.rule == rule
    assert bad.splitlines()[err.line - 1].find(mutation[1].split("=")[0]) >= 0


def test_validate_flag_reports_schema_path() -> None:
    xml = dump_string(_plan()).replace("<REQ_LOOPS>2</REQ_LOOPS>", "<REQ_LOOPS>many</REQ_LOOPS>")
    with pytest.raises(ValidationError) as info:
        load_string(xml, source="s.crd", validate=True)
    err = info.value
    assert (
        err.line
        == xml.splitlines().index(next(line for line in xml.splitlines() if "many" in line)) + 1
    )
    assert err.rule is not None and "uas_custom_tags.xsd" in err.rule
    assert "LOITER_INTENT/REQ_LOOPS" in str(err.field)


def test_not_a_crd_document() -> None:
    with pytest.raises(ValidationError, match="not a CRD document"):
        load_string("<UAS_Custom/>")
    with pytest.raises(ValidationError, match="namespace"):
        load_string('<CRD xmlns="urn:real-icd"/>')
    with pytest.raises(ValidationError, match="exactly one MISSION"):
        load_string(f'<c:CRD xmlns:c="{NS}" VERSION="1"/>')


@settings(max_examples=150, deadline=None)
@given(plans(max_waypoints=2))
def test_mutated_exports_either_load_or_raise_project_errors(plan: MissionPlan) -> None:
    xml = dump_string(plan)
    loaded = 0
    for cut in (len(xml) // 3, len(xml) // 2, len(xml) - 20):
        try:
            load_string(xml[:cut] + xml[cut + 7 :])
            loaded += 1
        except GatewayError as exc:  # the only thing allowed to escape
            assert exc.message
    assert 0 <= loaded <= 3


def test_demo_plan_example_is_valid() -> None:
    demo = ROOT / "examples" / "demo_plan.crd"
    if not demo.is_file():
        pytest.skip("examples/demo_plan.crd not written yet")
    text = demo.read_text()
    assert validate_string(text, source=str(demo)) == []
    plan = load_string(text)
    assert plan.waypoints()
    assert dump_string(plan) == text


def test_bench_plan_round_trips_small(capsys: pytest.CaptureFixture[str]) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_crd", ROOT / "bench" / "bench_crd.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--waypoints", "60", "--repeat", "1", "--json"]) == 0
    assert '"round_trip_identical": true' in capsys.readouterr().out


@settings(max_examples=100, deadline=None)
@given(plans(max_waypoints=4), st.data())
def test_random_attribute_values_load_or_raise_project_errors(
    plan: MissionPlan, data: st.DataObject
) -> None:
    """Well-formed documents with a hostile attribute value or element text: a model or a
    GatewayError, and whatever loads writes back and reloads to the same model."""
    root = parse(dump_string(plan))
    value = data.draw(
        st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs", "Cc")), max_size=12)
    )
    leaves = [e for e in root.iter() if e.text and not len(e)]
    if leaves and data.draw(st.booleans()):
        data.draw(st.sampled_from(leaves)).text = value
    else:
        elements = [e for e in root.iter() if e.attrib]
        el = data.draw(st.sampled_from(elements))
        el.set(data.draw(st.sampled_from(sorted(el.attrib))), value)
    xml = etree.tostring(root, encoding="unicode")
    try:
        again = load_string(xml)
    except GatewayError as exc:
        assert exc.message and exc.line is not None
    else:
        assert isinstance(again, MissionPlan)
        try:
            text = dump_string(again)
        except GatewayError:
            return
        assert load_string(text) == again


def test_unresolved_eei_reference_points_at_the_reference() -> None:
    xml = dump_string(_plan()).replace('<crd:EEI ID="EEI_1"/>', "")
    errors = validate_string(xml, source="e.crd")
    assert len(errors) == 1
    assert "EEI_1" in errors[0].message
    assert errors[0].line is not None
    assert "<EEI_ID>EEI_1</EEI_ID>" in xml.splitlines()[errors[0].line - 1]
