"""DLI datagrams of #4000 and #13002: round trips over every presence vector, and datagrams
built by hand from the layout of the standard (Table B1-3 wrapper, the message tables), not by
our encoder."""

from __future__ import annotations

import math
import struct
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gateway.dli_upload.codec import (
    DliMessage,
    decode_datagram,
    decode_message,
    encode_datagram,
)
from gateway.dli_upload.database import load_database
from gateway.dli_upload.table import FieldDef, FieldKind, MessageDef
from gateway.errors import DecodeError

DB = load_database()
TYPES = (4000, 13002)


def _on_grid(f: FieldDef, raw: int) -> Any:
    """The engineering value of a raw count (seed L3580-3585: real = raw x LSB)."""
    if f.kind is FieldKind.TIME:
        return raw / 1000.0
    if f.kind.scaled:
        assert f.lsb is not None
        return f.lsb * raw
    return raw


def _raw_counts(f: FieldDef) -> st.SearchStrategy[int]:
    assert f.raw_min is not None and f.raw_max is not None
    if f.allowed is not None:
        return st.one_of(*(st.integers(a, b) for a, b in f.allowed))
    if f.bitmask is not None:
        mask = f.bitmask
        return st.integers(0, mask).map(lambda r: r & mask)
    return st.integers(f.raw_min, f.raw_max)


@st.composite
def _messages(draw: st.DrawFn, m: MessageDef) -> DliMessage:
    pv = draw(st.integers(0, (1 << len(m.fields)) - 1))  # any presence vector
    values = {f.key: _on_grid(f, draw(_raw_counts(f))) for f in m.fields if pv & f.bit}
    return DliMessage(
        m.type,
        values,
        ack_requested=draw(st.booleans()),
        source_id=draw(st.integers(0, 0xFFFFFFFF)),
        dest_id=draw(st.integers(0, 0xFFFFFFFF)),
        sequence=draw(st.integers(0, 0xFFFF)),
        version=draw(st.integers(0, 127)),
        checksum=draw(st.sampled_from([0, 2, 4])),
    )


MESSAGES = st.sampled_from([DB.by_type(t) for t in TYPES]).flatmap(_messages)


@given(msgs=st.lists(MESSAGES, min_size=1, max_size=3))
def test_decode_of_encode_is_the_message(msgs: list[DliMessage]) -> None:
    data = encode_datagram(msgs)
    first = decode_datagram(data)  # a new PV compiles its decoder here
    again = decode_datagram(data)  # and is decoded by it directly
    off = 0
    for sent, got, got2 in zip(msgs, first, again, strict=True):
        n = int.from_bytes(data[off + 2 : off + 4], "big")
        payload = data[off + 16 : off + 16 + n]
        assert got == got2
        assert type(got) is DliMessage and type(got.fields) is dict
        assert got == DliMessage(
            sent.type,
            sent.fields,
            sent.ack_requested,
            sent.source_id,
            sent.dest_id,
            sent.sequence,
            sent.version,
            sent.checksum,
            payload,
            None,
        )
        assert list(got.fields) == [
            f.key for f in DB.by_type(sent.type).fields if f.key in got.fields
        ]
        m, nxt = decode_message(data, off)
        assert m == got
        off = nxt
        # the payload alone decodes to the same fields
        assert DB.by_type(sent.type).decode(payload) == sent.fields
    assert off == len(data)


@pytest.mark.parametrize("mtype", TYPES)
def test_every_single_field_and_the_full_presence_vector(mtype: int) -> None:
    m = DB.by_type(mtype)
    full = {
        f.key: _on_grid(f, f.bitmask if f.bitmask is not None else f.raw_max or 0)
        for f in m.fields
        if f.kind is not FieldKind.TEXT
    }
    cases = [{}, full] + [{k: v} for k, v in full.items()]
    for values in cases:
        for cs in (0, 2, 4):
            msg = DliMessage(mtype, values, True, 7, 8, 9, 30, cs)
            (back,) = decode_datagram(encode_datagram(msg))
            assert back.fields == values and back.checksum == cs and back.error is None
            assert (back.ack_requested, back.source_id, back.dest_id, back.sequence) == (
                True,
                7,
                8,
                9,
            )


# --------------------------------------------------------------------------------------------
# datagrams built by hand

BAM4 = math.pi / 2**31  # Integer 4 BAM LSB (seed L3586-3590)
BAM2 = math.pi / 2**15


def _wrapper(n: int, mtype: int, props: int, src: int = 0x1B200001, dst: int = 0x1B000001) -> bytes:
    # Table B1-3: Sequence # (-1, L4261), Message Length, Source ID, Destination ID, Message
    # Type, Message Properties; big-endian (L3536)
    return struct.pack(">HHIIHH", 0xFFFF, n, src, dst, mtype, props)


def _payload_4000() -> bytes:
    """A full #4000 Inertial States (Table B1-63, seed L7743-7795): PV Unsigned 3 = 0x03FFFF,
    then the 18 fields in field order, each as printed."""
    return b"".join(
        [
            bytes.fromhex("03FFFF"),
            (757382400250).to_bytes(5, "big"),  # F1 Time Stamp, ms since 2000 (L3555)
            (2**29).to_bytes(4, "big", signed=True),  # F2 Latitude BAM: pi/4
            (-(2**30)).to_bytes(4, "big", signed=True),  # F3 Longitude BAM: -pi/2
            (-50000).to_bytes(3, "big", signed=True),  # F4 Altitude 0.02 m: -1000 m
            bytes([3]),  # F5 Altitude Type
            (610).to_bytes(2, "big", signed=True),  # F6 U_Speed 0.05 m/s: 30.5
            (-85).to_bytes(2, "big", signed=True),  # F7 V_Speed: -4.25
            (10).to_bytes(2, "big", signed=True),  # F8 W_Speed: 0.5
            (20).to_bytes(2, "big", signed=True),  # F9 U_Accel 0.005 m/s2: 0.1
            (-40).to_bytes(2, "big", signed=True),  # F10 V_Accel: -0.2
            (10).to_bytes(2, "big", signed=True),  # F11 W_Accel: 0.05
            (2**13).to_bytes(2, "big", signed=True),  # F12 Phi BAM 2: pi/4
            (-(2**14)).to_bytes(2, "big", signed=True),  # F13 Theta: -pi/2
            (-(2**15)).to_bytes(2, "big", signed=True),  # F14 Psi: -pi
            (20).to_bytes(2, "big", signed=True),  # F15 Phi_dot 0.0005 rad/s: 0.01
            (-40).to_bytes(2, "big", signed=True),  # F16 Theta_dot: -0.02
            (60).to_bytes(2, "big", signed=True),  # F17 Psi_dot: 0.03
            (-209).to_bytes(2, "big", signed=True),  # F18 Magnetic Variation BAM 2
        ]
    )


def _payload_13002() -> bytes:
    """#13002 AV Position Waypoint (Table B1-76) with fields 1, 2, 3, 4, 6 and 16 (PV Unsigned
    3 = 0x00802F)."""
    return b"".join(
        [
            bytes.fromhex("00802F"),
            (1500).to_bytes(5, "big"),  # F1 Time Stamp: 1.5 s
            (17).to_bytes(2, "big"),  # F2 Waypoint Number
            (-(2**29)).to_bytes(4, "big", signed=True),  # F3 latitude BAM: -pi/4
            (2**31 - 1).to_bytes(4, "big", signed=True),  # F4 longitude BAM: just below pi
            (7500).to_bytes(3, "big", signed=True),  # F6 altitude 0.02 m: 150 m
            (0x000102).to_bytes(3, "big"),  # F16 Activity ID
        ]
    )


def _check_4000(f: dict[str, Any]) -> None:
    assert list(f) == [x.key for x in DB.by_type(4000).fields]
    assert f["time_stamp"] == 757382400.25
    assert f["latitude"] == pytest.approx(math.pi / 4, abs=BAM4)
    assert f["longitude"] == pytest.approx(-math.pi / 2, abs=BAM4)
    assert f["altitude"] == pytest.approx(-1000.0)
    assert f["altitude_type"] == 3
    assert (f["u_speed"], f["v_speed"], f["w_speed"]) == pytest.approx((30.5, -4.25, 0.5))
    assert (f["u_accel"], f["v_accel"], f["w_accel"]) == pytest.approx((0.1, -0.2, 0.05))
    assert f["phi"] == pytest.approx(math.pi / 4) and f["theta"] == pytest.approx(-math.pi / 2)
    assert f["psi"] == -math.pi
    assert (f["phi_dot"], f["theta_dot"], f["psi_dot"]) == pytest.approx((0.01, -0.02, 0.03))
    assert f["magnetic_variation"] == pytest.approx(-209 * BAM2)


def test_hand_built_4000_without_and_with_checksums() -> None:
    p = _payload_4000()
    assert len(p) == 46 and len(_payload_13002()) == 24
    for props, cs in ((0x1E00, 0), (0x9E40, 2), (0x1E80, 4)):
        body = _wrapper(46, 4000, props) + p
        tail = (sum(body) & (0xFFFF if cs == 2 else 0xFFFFFFFF)).to_bytes(cs, "big") if cs else b""
        for _ in range(2):  # first use compiles the PV's decoder, the second runs it
            (m,) = decode_datagram(body + tail)
            assert m.type == 4000 and m.checksum == cs and m.raw == p and m.error is None
            assert m.ack_requested is (props >= 0x8000) and m.version == 30
            assert (m.source_id, m.dest_id, m.sequence) == (0x1B200001, 0x1B000001, 0xFFFF)
            _check_4000(m.fields)


def test_hand_built_datagram_of_two_messages() -> None:
    a = _wrapper(46, 4000, 0x1E40) + _payload_4000()
    a += (sum(a) & 0xFFFF).to_bytes(2, "big")
    b = _wrapper(24, 13002, 0x1E00, src=5, dst=6) + _payload_13002()
    data = a + b
    for _ in range(2):
        m1, m2 = decode_datagram(data)
        _check_4000(m1.fields)
        assert m1.checksum == 2
        assert m2.type == 13002 and (m2.source_id, m2.dest_id) == (5, 6) and m2.checksum == 0
        assert m2.fields == {
            "time_stamp": 1.5,
            "waypoint_number": 17,
            "waypoint_to_latitude_or_relative_y": pytest.approx(-math.pi / 4),
            "waypoint_to_longitude_or_relative_x": pytest.approx(math.pi - BAM4),
            "waypoint_to_altitude": pytest.approx(150.0),
            "activity_id": 0x000102,
        }
        assert decode_message(data, len(a))[1] == len(data)


def test_hand_built_faults_name_the_field_once_the_decoder_is_compiled() -> None:
    p = _payload_4000()
    good = _wrapper(46, 4000, 0x1E40) + p
    good += (sum(good) & 0xFFFF).to_bytes(2, "big")
    decode_datagram(good)  # the PV's decoder is compiled
    cases: list[tuple[bytes, str, int]] = [
        (good[:-1], "message_length", 2),  # checksum byte missing
        (good[:-1] + bytes([good[-1] ^ 1]), "checksum", 62),
        (good[:14] + b"\x1e\xc0" + good[16:], "message_properties", 14),  # code 11
        (_wrapper(45, 4000, 0x1E00) + p[:45], "magnetic_variation", 61),  # ends inside F18
        (_wrapper(47, 4000, 0x1E00) + p + b"\x00", "presence_vector", 62),  # a byte after it
        (good[:10], "wrapper", 0),
    ]
    for data, field, offset in cases:
        with pytest.raises(DecodeError) as ei:
            decode_datagram(data)
        assert (ei.value.field, ei.value.offset) == (field, offset), data.hex()
    # lenient: the bad message is reported, the next one decoded
    bad = good[:-1] + bytes([good[-1] ^ 1])
    other = _wrapper(24, 13002, 0x1E00) + _payload_13002()
    m1, m2 = decode_datagram(bad + other, strict=False)
    assert m1.fields == {} and m1.error and "bad checksum" in m1.error and m1.raw == p
    assert m2.error is None and m2.fields["activity_id"] == 0x000102


def test_text_fault_in_a_compiled_decoder() -> None:
    m = DB.by_type(13000)
    good = encode_datagram(DliMessage(13000, {"mission_id": "M1", "mission_plan_mode": 2}))
    decode_datagram(good)
    start = 16 + m.pv_bytes
    bad = good[:start] + b"\xe9" + good[start + 1 :]
    with pytest.raises(DecodeError) as ei:
        decode_datagram(bad)
    assert ei.value.field == "mission_id" and ei.value.offset == start
    (lenient,) = decode_datagram(bad, strict=False)
    assert lenient.fields == {} and lenient.error and "non-ASCII" in lenient.error
