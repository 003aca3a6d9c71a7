"""The generated fast paths give exactly what the general codec gives."""

from __future__ import annotations

import contextlib
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gateway.errors import EncodeError
from gateway.klv import st0601
from gateway.klv.st0601 import ERROR, decode_packet, encode_packet

TAGS_26 = [
    3,
    5,
    6,
    7,
    8,
    10,
    11,
    12,
    13,
    14,
    15,
    16,
    17,
    18,
    19,
    20,
    21,
    22,
    23,
    24,
    25,
    56,
    64,
    65,
]


def _general(items: dict[int, object], ts: int) -> bytes:
    st0601._ENC_PLANS.clear()
    st0601._LAST_PLAN = (None, None)
    saved = st0601._fast.build_encoder
    st0601._fast.build_encoder = lambda keys, env, sample=None: None  # type: ignore[assignment]
    try:
        return encode_packet(items, timestamp=ts)
    finally:
        st0601._fast.build_encoder = saved  # type: ignore[assignment]
        st0601._ENC_PLANS.clear()
        st0601._LAST_PLAN = (None, None)


def _fast(items: dict[int, object], ts: int, **kw: object) -> bytes:
    """encode_packet on its compiled plan (plans are compiled on a key set's second use)."""
    with contextlib.suppress(EncodeError):
        encode_packet(items, timestamp=ts, **kw)  # type: ignore[arg-type]
    assert st0601._ENC_PLANS.get(tuple(items)) is not None or tuple(items) in st0601._ENC_SEEN
    out = encode_packet(items, timestamp=ts, **kw)  # type: ignore[arg-type]
    assert st0601._ENC_PLANS.get(tuple(items)) is not None
    return out


def _values(draw: st.DrawFn) -> dict[int, object]:
    out: dict[int, object] = {}
    for tag in TAGS_26:
        spec = st0601.TAGS[tag]
        if spec.family is st0601.Family.UTF8:
            out[tag] = draw(st.text(max_size=20))
        elif spec.family in (st0601.Family.UMAP, st0601.Family.SMAP):
            # a little beyond the range too: both paths must agree at the edges
            step = (spec.hi - spec.lo) / (1 << (8 * spec.fixed_len))
            out[tag] = draw(st.floats(spec.lo - 2 * step, spec.hi + 2 * step))
        else:
            out[tag] = draw(st.integers(0, 255))
    return out


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_fast_encoder_equals_general(data: st.DataObject) -> None:
    items = _values(data.draw)
    ts = data.draw(st.integers(0, 2**64 - 1))
    try:
        fast: bytes | None = _fast(items, ts)
    except EncodeError:
        fast = None
    try:
        general: bytes | None = _general(items, ts)
    except EncodeError:
        general = None
    assert fast == general


def test_fast_encoder_falls_back_for_errors_and_specials() -> None:
    base = {5: 10.0, 6: 1.0, 13: 45.0}
    _fast(base, 1)  # plan compiled
    with pytest.raises(EncodeError):
        encode_packet({5: 400.0, 6: 1.0, 13: 45.0}, timestamp=1)
    with pytest.raises(EncodeError):
        encode_packet({5: 10.0, 6: -25.0, 13: 45.0}, timestamp=1)
    with pytest.raises(EncodeError):
        encode_packet({5: math.nan, 6: 1.0, 13: 45.0}, timestamp=1)
    p = decode_packet(encode_packet({5: 10.0, 6: ERROR, 13: None}, timestamp=1))
    assert p[6] is ERROR and 13 not in p


def test_layout_decode_equals_general() -> None:
    items = {
        t: v for t, v in {3: "M1", 5: 12.5, 6: -3.0, 13: 60.1, 34: 2, 47: 3, 96: 100.0}.items()
    }
    pkts = [encode_packet(items | {5: float(i)}, timestamp=i) for i in range(4)]
    first = [decode_packet(p).values for p in pkts]  # later ones go through the compiled layout
    assert any(decode_packet(pkts[-1])._tuple is not None for _ in range(1))
    for p, v in zip(pkts, first, strict=True):
        q = decode_packet(p)
        assert q.values == v
        assert [it.value for it in q.items] == list(v.values())
    bad = bytearray(pkts[1])
    bad[-1] ^= 1
    assert not decode_packet(bytes(bad), strict=False).checksum_ok


def test_numpy_scalars_map_in_double_precision() -> None:
    np = pytest.importorskip("numpy")
    items = {
        5: np.float32(10.5),
        6: np.float64(-3.0),
        13: np.float16(45),
        14: np.float32(128.4268),
        65: np.uint8(19),
        110: np.int64(5),
        96: np.float32(100.0),
        39: np.int8(-5),
    }
    ts = np.uint64(10**15)
    first = encode_packet(items, timestamp=ts)
    again = _fast(items, ts)  # type: ignore[arg-type]  # compiled plan
    assert first == again == _general(items, int(ts))
    p = decode_packet(first)
    assert p[14] == pytest.approx(float(np.float32(128.4268)), abs=1e-7)


def test_single_struct_plan_with_changing_string_lengths() -> None:
    st0601._ENC_PLANS.clear()
    st0601._LAST_PLAN = (None, None)
    seq = ["M1", "MISSION01", "", "M1", "Ünïcødé", "x" * 127]
    _fast({3: seq[0], 5: 10.0, 13: 45.0, 10: "MQ1-B"}, 7)  # plan compiled for "M1"
    fast = [encode_packet({3: m, 5: 10.0, 13: 45.0, 10: "MQ1-B"}, timestamp=7) for m in seq]
    assert fast == [_general({3: m, 5: 10.0, 13: 45.0, 10: "MQ1-B"}, 7) for m in seq]
    assert [decode_packet(p)[3] for p in fast] == seq
