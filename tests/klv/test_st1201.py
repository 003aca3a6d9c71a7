"""ST 1201 IMAPB."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gateway.errors import DecodeError
from gateway.klv.st1201 import Imapb, ImapSpecial, imapb


def test_kwiver_values() -> None:
    # values of KWIVER test_klv_0601 (tags 103 and 112) survive the round trip exactly
    m = imapb(-900, 40000, 3)
    raw = m.encode(23456.234375)
    assert m.decode(raw) == 23456.234375
    assert imapb(0, 360, 2).decode(imapb(0, 360, 2).encode(125.0)) == 125.0


def test_parameters() -> None:
    m = Imapb(-900, 40000, 3)
    assert m.sf == 2.0 ** (23 - 16) and m.sr == 2.0 ** (16 - 23)
    assert m.z == m.sf * -900 - math.floor(m.sf * -900)
    assert Imapb(0, 100, 2).z == 0.0


def test_specials() -> None:
    m = imapb(0, 100, 2)
    assert m.decode(m.encode(math.inf)) == math.inf
    assert m.decode(m.encode(-math.inf)) == -math.inf
    assert math.isnan(m.decode(m.encode(math.nan)))
    assert m.decode(m.encode(-1.0)) == ImapSpecial("below_minimum", b"\xe0\x00")
    assert m.decode(m.encode(101.0)) == ImapSpecial("above_maximum", b"\xe1\x00")
    assert m.decode(b"\xc1\x00").kind == "user_defined"  # type: ignore[union-attr]
    assert m.decode(b"\x80\x01").kind == "reserved"  # type: ignore[union-attr]
    with pytest.raises(DecodeError):
        m.decode(b"\x00")


@given(st.floats(-1000, 1000), st.integers(1, 4))
def test_round_trip_within_resolution(v: float, n: int) -> None:
    m = imapb(-1000, 1000, n)
    got = m.decode(m.encode(v))
    assert isinstance(got, float)
    assert abs(got - v) <= m.sr


@given(st.integers(0, 2**23 - 1))
def test_encode_is_left_inverse_of_decode(raw: int) -> None:
    m = imapb(-900, 40000, 3)
    v = m.decode_int(raw)
    assert isinstance(v, float)
    if v <= 40000:  # code words past the range's top (2**bPow > b - a) are out of range
        assert m.encode_int(v) == raw
