"""BER lengths and BER-OID tags (SMPTE ST 336)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gateway.errors import DecodeError, EncodeError
from gateway.klv._ber import decode_ber_length, decode_ber_oid, encode_ber_length, encode_ber_oid


@pytest.mark.parametrize(
    ("n", "enc"),
    [(0, "00"), (127, "7f"), (128, "8180"), (255, "81ff"), (256, "820100"), (959, "8203bf")],
)
def test_ber_length_minimal_forms(n: int, enc: str) -> None:
    assert encode_ber_length(n) == bytes.fromhex(enc)
    assert decode_ber_length(bytes.fromhex(enc), 0, len(enc) // 2) == (n, len(enc) // 2)


def test_ber_length_any_long_form_accepted() -> None:
    assert decode_ber_length(b"\x81\x11", 0, 2) == (17, 2)  # klvtool long_form_length
    assert decode_ber_length(b"\x84\x00\x00\x00\x05", 0, 5) == (5, 5)


@pytest.mark.parametrize("bad", [b"", b"\x80", b"\x82\x01", b"\x89" + bytes(9)])
def test_ber_length_errors(bad: bytes) -> None:
    with pytest.raises(DecodeError) as ei:
        decode_ber_length(bad, 0, len(bad))
    assert ei.value.offset == 0


@pytest.mark.parametrize(
    ("tag", "enc"),
    [
        (1, "01"),
        (127, "7f"),
        (128, "8100"),
        (130, "8102"),
        (141, "810d"),
        (143, "810f"),
        (16384, "818000"),
    ],
)
def test_ber_oid(tag: int, enc: str) -> None:
    assert encode_ber_oid(tag) == bytes.fromhex(enc)
    assert decode_ber_oid(bytes.fromhex(enc), 0, len(enc) // 2) == (tag, len(enc) // 2)


def test_ber_oid_errors() -> None:
    with pytest.raises(DecodeError):
        decode_ber_oid(b"\x81", 0, 1)
    with pytest.raises(DecodeError):
        decode_ber_oid(b"\xff\xff\xff\xff\x01", 0, 5)
    with pytest.raises(EncodeError):
        encode_ber_oid(-1)
    with pytest.raises(EncodeError):
        encode_ber_length(-1)


@given(st.integers(0, 2**62))
def test_ber_length_round_trip(n: int) -> None:
    b = encode_ber_length(n)
    assert decode_ber_length(b, 0, len(b)) == (n, len(b))


@given(st.integers(0, 2**28 - 1))
def test_ber_oid_round_trip(n: int) -> None:
    b = encode_ber_oid(n)
    assert decode_ber_oid(b, 0, len(b)) == (n, len(b))
