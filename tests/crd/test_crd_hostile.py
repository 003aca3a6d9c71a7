"""XML is hostile input: billion laughs, XXE, oversize and over-deep documents are refused
before anything is built."""

from __future__ import annotations

from unittest import mock

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gateway.crd.reader as reader_mod
from gateway.crd import NS, Limits, check_safe, load_string
from gateway.crd._xml import parse
from gateway.errors import GatewayError, LimitError, ParseError

BILLION_LAUGHS = b"""<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol9 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
]>
<crd:CRD xmlns:crd="urn:stanag4586-gateway:crd-core:reconstruction:1" VERSION="1">&lol9;</crd:CRD>
"""

XXE_FILE = b"""<?xml version="1.0"?>
<!DOCTYPE r [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>
<crd:CRD xmlns:crd="urn:stanag4586-gateway:crd-core:reconstruction:1" VERSION="1">
<crd:MISSION ID="&xxe;"/></crd:CRD>"""

XXE_HTTP = b"""<?xml version="1.0"?>
<!DOCTYPE r SYSTEM "http://127.0.0.1:9/evil.dtd">
<crd:CRD xmlns:crd="urn:stanag4586-gateway:crd-core:reconstruction:1" VERSION="1"/>"""

PARAM_ENTITY = b"""<?xml version="1.0"?>
<!DOCTYPE r [<!ENTITY % p SYSTEM "http://127.0.0.1:9/p.dtd"> %p;]><r/>"""


def _never_built() -> mock._patch:
    """Patch the model builder so that a test fails if parsing ever got as far as building."""
    return mock.patch.object(
        reader_mod._Reader, "plan", side_effect=AssertionError("model built from hostile input")
    )


@pytest.mark.parametrize(
    ("doc", "line"),
    [(BILLION_LAUGHS, 2), (XXE_FILE, 2), (XXE_HTTP, 2), (PARAM_ENTITY, 2)],
    ids=["billion-laughs", "xxe-file", "xxe-http", "parameter-entity"],
)
def test_dtd_and_entities_refused_before_anything_is_built(doc: bytes, line: int) -> None:
    with pytest.raises(ParseError) as info:
        check_safe(doc, source="evil.crd")
    assert info.value.rule == "xml-no-dtd"
    assert info.value.line == line and info.value.source == "evil.crd"
    with _never_built(), pytest.raises(ParseError) as info2:
        load_string(doc, source="evil.crd")
    assert "passwd" not in str(info2.value) and "root:" not in str(info2.value)


def test_dtd_refused_in_utf16_too() -> None:
    doc = BILLION_LAUGHS.decode().replace('<?xml version="1.0"?>', "").encode("utf-16")
    with pytest.raises(ParseError) as info:
        check_safe(doc)
    assert info.value.rule == "xml-no-dtd"


def test_str_input_with_doctype_refused() -> None:
    with _never_built(), pytest.raises(ParseError):
        load_string(XXE_FILE.decode())


def test_entity_reference_without_declaration_is_a_parse_error() -> None:
    doc = f'<crd:CRD xmlns:crd="{NS}" VERSION="1"><crd:MISSION ID="&xxe;"/></crd:CRD>'
    with _never_built(), pytest.raises(ParseError) as info:
        load_string(doc, source="e.crd")
    assert info.value.line == 1 and info.value.rule == "xml-syntax"


def test_oversized_input_refused_before_parsing() -> None:
    limits = Limits(max_bytes=1000)
    doc = b"<a>" + b"x" * 2000 + b"</a>"
    with mock.patch("gateway.crd._xml.etree.iterparse") as ip, pytest.raises(LimitError) as info:
        parse(doc, limits=limits)
    ip.assert_not_called()
    assert info.value.rule == "xml-max-bytes"


def test_too_deep_refused_with_line() -> None:
    doc = ("<a>\n" * 40 + "</a>" * 40).encode()
    with _never_built(), pytest.raises(LimitError) as info:
        load_string(doc, limits=Limits(max_depth=30))
    assert info.value.rule == "xml-max-depth" and info.value.line == 31
    # libxml2's own hard limit (no huge_tree) also holds above ours.
    deep = ("<a>" * 300 + "</a>" * 300).encode()
    with pytest.raises(GatewayError):
        parse(deep, limits=Limits(max_depth=10_000))


def test_too_many_elements_refused() -> None:
    doc = ("<a>" + "<b/>" * 500 + "</a>").encode()
    with _never_built(), pytest.raises(LimitError) as info:
        load_string(doc, limits=Limits(max_elements=100))
    assert info.value.rule == "xml-max-elements"


def test_malformed_xml_has_line_and_column() -> None:
    with pytest.raises(ParseError) as info:
        load_string(b"<a>\n<b>\n</a>", source="m.crd")
    assert info.value.line == 3 and info.value.column is not None


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300) | st.text(max_size=300))
def test_arbitrary_input_loads_or_raises_project_error(data: bytes | str) -> None:
    try:
        load_string(data)
    except GatewayError:
        pass
    else:  # pragma: no cover - random bytes are never a plan
        pytest.fail("random input accepted as a plan")
