"""Any input either decodes or raises gateway.errors.DecodeError -- nothing else."""

from __future__ import annotations

import json
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from gateway.errors import DecodeError
from gateway.klv._ber import UAS_LS_KEY
from gateway.klv.st0601 import Packet, decode_packet, encode_packet, iter_packets

SEED = encode_packet(
    {
        3: "MISSION01",
        5: 159.97,
        6: -0.43,
        13: 60.17,
        48: b"\x01\x01\x01",
        74: b"\x03\x02ab",
        96: 13898.5,
        143: b"\x07",
    },
    timestamp=1_224_807_209_913_000,
)


def _touch(p: Packet) -> None:
    for it in p.items:
        str(it.value)
    p.values  # noqa: B018
    json.dumps(p.to_dict(), allow_nan=False)  # what `gateway klv dump --json` prints


def _decode_all(data: bytes, strict: bool) -> None:
    try:
        p = decode_packet(data, strict=strict)
        _touch(p)
    except DecodeError:
        pass
    try:
        for q in iter_packets(data, strict=strict):
            _touch(q)
    except DecodeError:
        pass


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300), st.booleans())
def test_random_bytes(data: bytes, strict: bool) -> None:
    _decode_all(data, strict)
    _decode_all(UAS_LS_KEY + data, strict)


@settings(max_examples=400, deadline=None)
@given(st.data(), st.booleans())
def test_mutated_real_packet(data: st.DataObject, strict: bool) -> None:
    buf = bytearray(SEED)
    for _ in range(data.draw(st.integers(1, 6))):
        i = data.draw(st.integers(0, len(buf) - 1))
        op = data.draw(st.sampled_from(["flip", "set", "cut", "insert"]))
        if op == "flip":
            buf[i] ^= 1 << data.draw(st.integers(0, 7))
        elif op == "set":
            buf[i] = data.draw(st.integers(0, 255))
        elif op == "cut":
            del buf[i:]
            if not buf:
                break
        else:
            buf[i:i] = data.draw(st.binary(min_size=1, max_size=4))
    _decode_all(bytes(buf), strict)


def _fixup(buf: bytearray) -> bytes:
    n = len(buf) - 2
    ck = ((sum(buf[0:n:2]) << 8) + sum(buf[1:n:2])) & 0xFFFF
    buf[-2:] = ck.to_bytes(2, "big")
    return bytes(buf)


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_mutated_values_with_valid_checksum(data: st.DataObject) -> None:
    # keep the checksum right so that strict decoding reaches the value converters
    buf = bytearray(SEED)
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(18, len(buf) - 3))
        buf[i] = data.draw(st.integers(0, 255))
    _decode_all(_fixup(buf), True)


def test_no_other_exception_types_on_edge_cases() -> None:
    cases: list[Any] = [
        b"",
        UAS_LS_KEY,
        UAS_LS_KEY + b"\x80",
        UAS_LS_KEY + b"\x00",
        UAS_LS_KEY + b"\x02\x02\x08",
    ]
    for c in cases:
        _decode_all(c, True)
        _decode_all(c, False)


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 200), st.binary(max_size=40))
def test_every_value_decoder(tag: int, value: bytes) -> None:
    from gateway.klv.st0601 import decode_value

    try:
        v = decode_value(tag, value)
    except DecodeError:
        return
    from gateway.klv.st0601 import _jsonable

    json.dumps(_jsonable(v), allow_nan=False)


_ANY_VALUE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=140),
    st.binary(max_size=20),
    st.lists(st.integers(), max_size=2),
    st.dictionaries(st.integers(1, 30), st.floats(-10, 10), max_size=2),
)


@settings(max_examples=300, deadline=None)
@given(
    st.dictionaries(st.integers(1, 160), _ANY_VALUE, min_size=1, max_size=6),
    st.sampled_from(["error", "clamp", "indicator"]),
)
def test_encode_arbitrary_values(items: dict[int, Any], policy: str) -> None:
    from gateway.errors import EncodeError

    try:
        pkt = encode_packet(items, timestamp=1, out_of_range=policy)
    except EncodeError:
        return
    p = decode_packet(pkt, strict=False)
    assert p.checksum_ok and p.tags()[0] == 2 and p.tags()[-1] == 1
