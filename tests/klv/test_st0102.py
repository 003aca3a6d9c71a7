"""ST 0102 security local set (ST 0601 tag 48) and its mapping to the model."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gateway.errors import DecodeError, EncodeError
from gateway.klv._ber import SECURITY_LS_KEY
from gateway.klv.st0102 import (
    CountryCodingMethod,
    SecurityClassification,
    SecurityLocalSet,
    classification_to_security,
    decode_security,
    encode_security,
    security_to_classification,
)
from gateway.klv.st0601 import decode_packet, encode_packet
from gateway.model.classification import Classification, Level

# the tag 48 value of the ST 0902 dynamic+constant example (klvdata sample)
ST0902_SET = bytes.fromhex("01010102010703052f2f5553410c01070d060055005300411602000a")


def test_decode_st0902_example_set() -> None:
    s = decode_security(ST0902_SET)
    assert s.classification is SecurityClassification.UNCLASSIFIED
    assert s.country_coding_method is CountryCodingMethod.STANAG_1059_THREE_LETTER
    assert s.classifying_country == "//USA"
    assert s.object_country_codes == "USA"  # UTF-16
    assert s.version == 10
    assert encode_security(s) == ST0902_SET


def test_model_round_trip() -> None:
    c = Classification(
        level=Level.SECRET,
        marking="NATO SECRET//REL TO USA, GBR",
        releasable_to=["USA", "GBR"],
        caveats=["NOFORN", "ORCON"],
        system="NATO",
    )
    s = classification_to_security(c)
    assert s.classification is SecurityClassification.SECRET
    assert s.classifying_country == "//NATO" and s.version == 12
    assert s.releasing_instructions == "USA GBR" and s.caveats == "NOFORN//ORCON"
    for tag in (1, 2, 3, 12, 13, 22):  # the ST 0902 minimum security items
        assert encode_security(s).count(bytes((tag,))) >= 1
    pkt = encode_packet({48: c}, timestamp=0)
    back = security_to_classification(decode_packet(pkt)[48])
    assert back.level is Level.SECRET and back.releasable_to == ["USA", "GBR"]
    assert back.caveats == ["NOFORN", "ORCON"] and back.system == "NATO"
    assert back.marking == c.marking


def test_standalone_and_unknown_items_kept() -> None:
    s = SecurityLocalSet(classification=1, unknown={30: b"\x01\x02"})
    b = encode_security(s, standalone=True)
    assert b.startswith(SECURITY_LS_KEY)
    assert decode_security(b) == s
    body = encode_security(s)
    assert decode_security(body).unknown == {30: b"\x01\x02"}


def test_errors() -> None:
    with pytest.raises(DecodeError):
        decode_security(b"\x01\x02\x03")  # item runs past the end
    with pytest.raises(DecodeError):
        decode_security(b"\x01\x02\x00\x01")  # classification must be 1 byte
    with pytest.raises(DecodeError):
        security_to_classification(SecurityLocalSet())
    with pytest.raises(EncodeError):
        encode_security(SecurityLocalSet(caveats="x" * 33))
    with pytest.raises(EncodeError):
        encode_security("SECRET")  # type: ignore[arg-type]


@given(st.binary(max_size=64))
def test_decode_arbitrary_bytes_only_raises_decode_error(data: bytes) -> None:
    try:
        s = decode_security(data)
    except DecodeError:
        return
    assert isinstance(s, SecurityLocalSet)
