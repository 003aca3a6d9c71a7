"""DLI codec: golden vectors computed by hand from the seed tables, wrapper, datagrams."""

from __future__ import annotations

import math
import struct
from datetime import UTC, datetime
from pathlib import Path

import pytest

from gateway.dli_upload.codec import (
    DliMessage,
    checksum,
    datetime_to_dli_time,
    decode_datagram,
    decode_message,
    dli_time_to_datetime,
    encode_datagram,
    message_properties,
    pack_datagrams,
)
from gateway.dli_upload.database import load_database
from gateway.dli_upload.table import MessageDef, default_table_path
from gateway.errors import DecodeError, EncodeError, ValidationError

DB = load_database()

# The #13002 of ../shared/notes/dli.md section 2.7, recomputed here field by field from the
# seed rules rather than copied: BAM I4 LSB = pi/2^31 (L3586-3590), 0.02 m (Table B1-76),
# 0.5 m/s, time = ms since 2000-01-01 (L3555-3557), PV bit k-1 = field k (L4376-4383).
WP_VALUES = {
    "time_stamp": datetime_to_dli_time(datetime(2024, 1, 1, tzinfo=UTC)),
    "waypoint_number": 1,
    "waypoint_to_latitude_or_relative_y": math.radians(51.5),
    "waypoint_to_longitude_or_relative_x": math.radians(-1.25),
    "location_type": 0,
    "waypoint_to_altitude": 150.0,
    "waypoint_altitude_type": 3,
    "waypoint_to_speed": 25.0,
    "waypoint_speed_type": 1,
    "next_waypoint": 2,
    "turn_type": 0,
    "optional_messages_for_waypoint": 0x01,
    "activity_id": 0,
}


def _golden_13002_payload() -> bytes:
    ms = (datetime(2024, 1, 1, tzinfo=UTC) - datetime(2000, 1, 1, tzinfo=UTC)).total_seconds()
    ms = int(ms) * 1000
    lat = round(math.radians(51.5) / (math.pi / 2**31))
    lon = round(math.radians(-1.25) / (math.pi / 2**31))
    pv = sum(1 << (k - 1) for k in (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 14, 15, 16))
    return (
        pv.to_bytes(3, "big")
        + ms.to_bytes(5, "big")
        + (1).to_bytes(2, "big")
        + lat.to_bytes(4, "big", signed=True)
        + lon.to_bytes(4, "big", signed=True)
        + b"\x00"
        + (7500).to_bytes(3, "big", signed=True)  # 150 m / 0.02
        + b"\x03"
        + (50).to_bytes(2, "big")  # 25 m/s / 0.5
        + b"\x01"
        + (2).to_bytes(2, "big")
        + b"\x00"
        + b"\x01"
        + (0).to_bytes(3, "big")
    )


def test_golden_13002_payload() -> None:
    golden = _golden_13002_payload()
    assert golden[:3] == bytes.fromhex("00E3FF")
    assert golden[3:8] == bytes.fromhex("B057824800")
    assert golden[10:18] == bytes.fromhex("249F49F5FF1C71C7")
    m = DB.by_type(13002)
    assert m.encode(WP_VALUES) == golden
    back = m.decode(golden)
    assert set(back) == set(WP_VALUES)
    assert back["waypoint_to_altitude"] == pytest.approx(150.0)
    assert math.degrees(back["waypoint_to_latitude_or_relative_y"]) == pytest.approx(51.5, abs=1e-7)


def test_golden_13002_datagram_with_ack_and_checksum() -> None:
    payload = _golden_13002_payload()
    # Table B1-3: seq 0xFFFF (L4261), length, src, dst, type 13002, props: ack bit 15,
    # version 30 in bits 14-8 (Table B1-4), checksum code 01 in bits 7-6 (Table B1-5).
    head = struct.pack(">HHIIHH", 0xFFFF, len(payload), 0x1B200001, 0x1B000001, 13002, 0x9E40)
    body = head + payload
    golden = body + (sum(body) % 65536).to_bytes(2, "big")
    assert golden[-2:] == bytes.fromhex("0CFB")  # the value of notes/dli.md section 2.7
    msg = DliMessage(13002, WP_VALUES, ack_requested=True, source_id=0x1B200001, dest_id=0x1B000001)
    assert encode_datagram([msg], checksum=2) == golden
    (back,) = decode_datagram(golden)
    assert back.type == 13002
    assert back.ack_requested is True
    assert (back.source_id, back.dest_id) == (0x1B200001, 0x1B000001)
    assert back.version == 30 and back.checksum == 2 and back.sequence == 0xFFFF
    assert back.fields["next_waypoint"] == 2
    assert back.raw == payload


def test_message_properties_bits() -> None:
    assert message_properties(False) == 0x1E00
    assert message_properties(True) == 0x9E00
    assert message_properties(False, checksum_length=2) == 0x1E40
    assert message_properties(False, checksum_length=4) == 0x1E80
    assert message_properties(True, 30, 2) == 0x9E40


def test_checksum_4_bytes_and_bad_checksum() -> None:
    msg = DliMessage(16002, {"time_stamp": 1.5})
    data = encode_datagram(msg, checksum=4)
    assert len(data) == 16 + 6 + 4
    assert int.from_bytes(data[-4:], "big") == sum(data[:-4])
    assert checksum(data[:-4], 4) == sum(data[:-4])
    assert decode_datagram(data)[0].fields == {"time_stamp": 1.5}
    bad = data[:-1] + bytes([(data[-1] + 1) % 256])
    with pytest.raises(DecodeError) as ei:
        decode_datagram(bad)
    assert ei.value.field == "checksum"
    assert ei.value.offset == 22


def test_several_messages_in_one_datagram() -> None:
    msgs = [
        DliMessage(13000, {"mission_id": "M1", "mission_plan_mode": 2}, checksum=2),
        DliMessage(14000, {"mission_id": "M1", "status": 1, "percent_complete": 100}),
        DliMessage(17000, {"original_message_time_stamp": 12.345, "original_message_type": 13000}),
    ]
    data = encode_datagram(msgs)
    back = decode_datagram(data)
    assert [m.type for m in back] == [13000, 14000, 17000]
    assert back[0].checksum == 2 and back[1].checksum == 0
    assert back[0].fields == {"mission_id": "M1", "mission_plan_mode": 2}
    assert back[1].fields["percent_complete"] == 100
    assert back[2].fields["original_message_time_stamp"] == 12.345
    # walking by hand: 16 + len + checksum
    n0 = int.from_bytes(data[2:4], "big")
    assert int.from_bytes(data[16 + n0 + 2 + 12 : 16 + n0 + 2 + 14], "big") == 14000
    m, off = decode_message(data, 0)
    assert off == 16 + n0 + 2 and m.type == 13000


def test_wire_order_follows_field_numbers_14000() -> None:
    # Table B1-81: Mission ID (0900.06) is F#2, Status (0900.04) F#3 (seed L9222-9226)
    p = DB.by_type(14000).encode({"mission_id": "AB", "status": 2})
    assert p == bytes([0b110]) + b"AB" + bytes(18) + b"\x02"


def test_time_helpers() -> None:
    t = datetime(2024, 1, 1, tzinfo=UTC)
    assert datetime_to_dli_time(t) == 757382400.0
    assert dli_time_to_datetime(757382400.0) == t
    p = DB.by_type(16002).encode({"time_stamp": t})  # datetimes are accepted too
    assert p[1:] == bytes.fromhex("B057824800")


def test_out_of_range_names_message_field_range() -> None:
    m = DB.by_type(13002)
    with pytest.raises(EncodeError) as ei:
        m.encode({"waypoint_number": 0})  # 1 <= x <= 65535 (seed L8671)
    e = ei.value
    assert e.field == "waypoint_number"
    assert "13002" in str(e) and "1 <= x <= 65535" in str(e)
    with pytest.raises(EncodeError, match="waypoint_to_altitude"):
        m.encode({"waypoint_to_altitude": 100_000.5})
    with pytest.raises(EncodeError, match="location_type"):
        m.encode({"location_type": 2})
    with pytest.raises(EncodeError, match="no field"):
        m.encode({"lattitude": 1.0})
    with pytest.raises(EncodeError, match="integer"):
        m.encode({"waypoint_number": 1.5})
    with pytest.raises(EncodeError, match="number"):
        m.encode({"waypoint_to_speed": "fast"})
    with pytest.raises(EncodeError, match="mission_id"):
        DB.by_type(13000).encode({"mission_id": "x" * 20})  # 19 characters + NUL max


def test_absent_and_none_fields_are_off_the_wire() -> None:
    m = DB.by_type(13000)
    assert m.encode({}) == b"\x00"
    assert m.encode({"mission_id": None, "mission_plan_mode": 3}) == b"\x04\x03"


def test_decode_errors_carry_offset_and_field() -> None:
    m = DB.by_type(13002)
    p = m.encode(WP_VALUES)
    with pytest.raises(DecodeError) as ei:
        m.decode(p[:-1])
    assert ei.value.field == "activity_id"
    with pytest.raises(DecodeError) as ei:
        m.decode(b"\x01\x00\x00")  # bit 16 set: #13002 has 16 fields
    assert ei.value.field == "presence_vector"
    data = encode_datagram(DliMessage(13002, WP_VALUES))
    with pytest.raises(DecodeError) as ei:
        decode_datagram(data[:-3])
    assert ei.value.field == "message_length"
    unknown = data[:12] + (50001).to_bytes(2, "big") + data[14:]
    with pytest.raises(DecodeError, match="unknown message type"):
        decode_datagram(unknown)
    (lenient,) = decode_datagram(unknown, strict=False)
    assert lenient.error and lenient.fields == {} and lenient.raw == p


def test_pack_datagrams_respects_548() -> None:
    msgs = [DliMessage(13002, dict(WP_VALUES, waypoint_number=i)) for i in range(1, 60)]
    grams = pack_datagrams(msgs, checksum=2)
    assert all(len(g) <= 548 for g in grams)
    back = [m for g in grams for m in decode_datagram(g)]
    assert [m.fields["waypoint_number"] for m in back] == list(range(1, 60))
    with pytest.raises(EncodeError, match="548"):
        encode_datagram(msgs)


def test_bad_wrapper_values_refused() -> None:
    for kw, field in (
        ({"version": 128}, "version"),
        ({"source_id": -1}, "source_id"),
        ({"dest_id": 1 << 32}, "dest_id"),
        ({"sequence": 70000}, "sequence"),
    ):
        with pytest.raises(EncodeError) as ei:
            encode_datagram(DliMessage(16002, {}, **kw))  # type: ignore[arg-type]
        assert ei.value.field == field
    with pytest.raises(EncodeError, match="checksum"):
        encode_datagram(DliMessage(16002), checksum=3)
    with pytest.raises(EncodeError, match="mapping"):
        encode_datagram(DliMessage(16002, None))  # type: ignore[arg-type]
    with pytest.raises(EncodeError, match="not in the DLI message table"):
        encode_datagram(DliMessage(50001, {"x": 1}))
    private = encode_datagram(DliMessage(50001, raw=b"\x01\x02"))
    (back,) = decode_datagram(private, strict=False)
    assert back.type == 50001 and back.raw == b"\x01\x02" and back.error


def test_lenient_bad_checksum_keeps_the_other_messages() -> None:
    msgs = [
        DliMessage(14000, {"status": 0}, checksum=2),
        DliMessage(14000, {"status": 1}, checksum=2),
        DliMessage(16002, {"time_stamp": 2.0}, checksum=4),
    ]
    data = bytearray(encode_datagram(msgs))
    first_len = 16 + 2 + 2
    data[first_len + 17] ^= 0x01  # a payload byte of the second message
    with pytest.raises(DecodeError, match="bad checksum"):
        decode_datagram(bytes(data))
    a, b, c = decode_datagram(bytes(data), strict=False)
    assert a.fields == {"status": 0} and a.error is None
    assert b.fields == {} and b.error and "bad checksum" in b.error and b.type == 14000
    assert c.fields == {"time_stamp": 2.0}


def test_many_presence_vectors_keep_the_decoder_cache_bounded() -> None:
    """A peer cycling through presence vectors gets the right values and a bounded cache.

    The expected values are the raw limits of each field times its LSB, computed here from
    the table row, not by the codec."""
    import random

    from gateway.dli_upload.compiled import DECODE_CACHE_LIMIT

    db = load_database(default_table_path())  # a private database: its own codecs
    m = db.by_type(21101)
    rng = random.Random(7)
    vals = {f.key: (f.raw_min or 0) * (f.lsb or 1) if f.kind != "text" else "" for f in m.fields}
    cases = []
    for _ in range(DECODE_CACHE_LIMIT + 50):
        keys = [f.key for f in m.fields if rng.random() < 0.5]
        want = {k: vals[k] for k in keys}
        cases.append((m.encode(want), want))
    for p, want in cases:
        got = m.decode(p)
        assert got.keys() == want.keys()
        for k, v in want.items():
            assert got[k] == pytest.approx(v, abs=m.by_key[k].lsb or 0)
    assert len(db.codec(21101).decoders) <= DECODE_CACHE_LIMIT
    with pytest.raises(DecodeError, match=r"ends inside|after the last"):
        m.decode(cases[-1][0] + b"\x00")


def test_decode_accepts_bytearray_and_memoryview() -> None:
    m = DB.by_type(13000)
    p = m.encode({"mission_id": "M1", "route_id": "R", "mission_plan_mode": 2})
    assert m.decode(bytearray(p)) == m.decode(memoryview(p)) == m.decode(p)
    data = encode_datagram(DliMessage(13000, m.decode(p)))
    assert decode_datagram(memoryview(data))[0].fields == m.decode(p)


def test_golden_4000_signed_and_bam_fields() -> None:
    """#4000 (Table B1-63, seed L7743-7795) with negative and limit values, by hand."""
    m = DB.by_type(4000)
    vals = {
        "altitude": -1000.0,  # Integer 3, 0.02 m: -50000 = 0xFF3CB0
        "u_speed": -0.05,  # Integer 2, 0.05 m/s: -1 = 0xFFFF
        "theta": -math.pi / 2,  # Integer 2 BAM: -2^14 = 0xC000
        "psi": -math.pi,  # -2^15 = 0x8000
        "phi_dot": math.pi,  # Integer 2, 0.0005 rad/s: pi/0.0005 = 6283.19 -> 6283 = 0x188B
    }
    p = m.encode(vals)
    pv = (1 << 3) | (1 << 5) | (1 << 12) | (1 << 13) | (1 << 14)  # fields 4, 6, 13, 14, 15
    assert p == pv.to_bytes(3, "big") + bytes.fromhex("FF3CB0FFFFC0008000188B")
    back = m.decode(p)
    assert back["altitude"] == pytest.approx(-1000.0)
    assert back["theta"] == pytest.approx(-math.pi / 2)
    assert back["phi_dot"] == pytest.approx(3.1415)


def test_golden_17000_and_13000_with_4_byte_checksum() -> None:
    ack = DliMessage(
        17000,
        {"time_stamp": 1.0, "original_message_time_stamp": 0.5, "original_message_type": 13002},
        source_id=0x1B000001,
        dest_id=0x1B200001,
    )
    data = encode_datagram([ack], checksum=4)
    payload = b"\x07" + (1000).to_bytes(5, "big") + (500).to_bytes(5, "big") + b"\x32\xca"
    head = struct.pack(">HHIIHH", 0xFFFF, 13, 0x1B000001, 0x1B200001, 17000, 0x1E80)
    body = head + payload
    assert data == body + (sum(body) & 0xFFFFFFFF).to_bytes(4, "big")
    cmd = DB.by_type(13000).encode({"mission_id": "DEMO", "mission_plan_mode": 2, "activity_id": 0})
    # PV bits 1, 2, 5 (fields 2, 3, 6); Mission ID is Character 20 (seed L8558)
    assert cmd == bytes([0b100110]) + b"DEMO" + bytes(16) + b"\x02" + bytes(3)


def test_golden_2009_zeroize_encryption_keys_command() -> None:
    """#2009 (Table B1-51, seed L6714-6738), added by the recipe in docs/architecture.md.

    Expected bytes by hand: PV Unsigned 1 with fields 1-4 = 0x0F; Time Stamp Unsigned 5 at
    0.001 s (seed L6723): 1.5 s = 1500 = 00 00 00 05 DC; Zeroize Air Vehicle Integer 1 = 1;
    Zeroize GCS Integer 1 = 0; Activity ID Unsigned 3 = 0x000102."""
    m = DB.by_type(2009)
    vals = {"time_stamp": 1.5, "zeroize_air_vehicle": 1, "zeroize_gcs": 0, "activity_id": 258}
    golden = bytes.fromhex("0F00000005DC0100000102")
    assert m.encode(vals) == golden
    assert m.decode(golden) == vals
    with pytest.raises(EncodeError, match="Zeroize GCS"):
        m.encode({"zeroize_gcs": 2})  # 0 = Ignore, 1 = Command Zeroize only (seed L6727)
    (back,) = decode_datagram(encode_datagram(DliMessage(2009, vals)))
    assert back.fields == vals and back.type == 2009


def test_the_database_owns_one_codec_per_message_and_the_table_knows_none() -> None:
    import ast

    from gateway.dli_upload import table
    from gateway.dli_upload.database import MessageDatabase
    from gateway.dli_upload.table import load_table

    db = load_database(default_table_path())
    for m in db:
        assert m.codec is db.codec(m.type)  # one object, owned by the database
    with pytest.raises(ValidationError, match="another MessageDatabase"):
        MessageDatabase(list(db))  # a definition is bound once
    msgs, _ = load_table()
    with pytest.raises(ValidationError, match="belongs to no MessageDatabase"):
        msgs[0].encode({})
    tree = ast.parse(Path(table.__file__).read_text(encoding="utf-8"))
    imported = {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level}
    assert imported == set(), imported  # table.py imports no sibling module (no codec)


def test_generated_code_is_named_and_a_traceback_points_at_the_table_row() -> None:
    import linecache
    import traceback

    db = load_database(default_table_path())
    c = db.codec(13002)
    fn = c.encoder(WP_VALUES)
    assert fn.__name__ == "encode_13002_pv00E3FF"
    assert fn.__qualname__ == "MessageCodec[#13002].encode_pv00E3FF"
    src = "".join(linecache.getlines(fn.__code__.co_filename))
    f3 = db.by_type(13002).field(3)
    assert f"F3 {f3.key} ({f3.uid} {f3.printed_type}, bam seed L{f3.seed_line})" in src
    bad = {**WP_VALUES, "waypoint_to_speed": "fast"}
    try:
        fn(bad, 0, 0, 0, 0)
    except TypeError:
        tb = traceback.format_exc()
    else:  # pragma: no cover
        raise AssertionError("a str speed must not pack")
    assert "<dli #13002 encode pv 0x00E3FF>" in tb
    assert "F8 waypoint_to_speed" in tb  # the failing line, with its table row


def test_byte_sum_is_the_plain_byte_sum_at_every_size() -> None:
    # zlib.adler32 gives the exact sum only for chunks of at most 256 bytes: the sizes around
    # each chunk boundary, all-0xFF (the largest sums) and a mixed pattern
    from gateway.dli_upload.codec import byte_sum

    for n in (0, 1, 2, 255, 256, 257, 511, 512, 513, 544, 548, 1000, 6000):
        for data in (b"\xff" * n, bytes((i * 37 + 11) % 256 for i in range(n))):
            assert byte_sum(data) == sum(data), n
            assert byte_sum(bytearray(data)) == sum(data)
            assert byte_sum(memoryview(data)) == sum(data)
        assert checksum(b"\xff" * n, 2) == (255 * n) & 0xFFFF
        assert checksum(b"\xff" * n, 4) == 255 * n


def test_largest_message_checksums_round_trip() -> None:
    # a 528-byte payload (raw pass-through of a private message) with the wrapper is 544
    # bytes: three adler32 chunks, a sum beyond 65535 truncated to 2 bytes
    raw = b"\xff" * 528
    for cs in (2, 4):
        data = encode_datagram(DliMessage(50000, raw=raw), checksum=cs)
        body = data[:-cs]
        assert int.from_bytes(data[-cs:], "big") == sum(body) & (0xFFFF if cs == 2 else 0xFFFFFFFF)
        back = decode_datagram(data, strict=False)[0]
        assert back.raw == raw and back.error == "unknown message type 50000"


def test_fields_the_pack_range_checks_are_still_refused_by_name() -> None:
    # time stamps, full-circle BAM angles and full-width integers state no condition in the
    # generated encoder (the struct code refuses what the table refuses): out-of-range values
    # still raise an EncodeError naming the field, and +pi still wraps to -pi
    ins = DB.by_type(4000)
    wp = DB.by_type(13002)
    src = "".join(
        __import__("linecache").getlines(ins.codec.encoder({"psi": 0.0}).__code__.co_filename)
    )
    assert "<=" not in src  # psi needs no stated condition
    for m, key, value in (
        (ins, "time_stamp", -1.0),
        (ins, "time_stamp", 2.0**40 / 1000.0),
        (ins, "psi", math.pi + 0.001),
        (ins, "psi", -math.pi - 0.001),
        (ins, "longitude", 3 * math.pi),
        (wp, "next_waypoint", 65536),
        (wp, "next_waypoint", -1),
        (wp, "activity_id", 1 << 24),
    ):
        with pytest.raises(EncodeError) as ei:
            m.encode({key: value})
        assert ei.value.field == key, (key, value)
    assert ins.decode(ins.encode({"psi": math.pi}))["psi"] == -math.pi
    assert ins.decode(ins.encode({"longitude": math.pi}))["longitude"] == -math.pi
    last = (1 << 40) - 1
    assert ins.decode(ins.encode({"time_stamp": last / 1000.0}))["time_stamp"] == last / 1000.0


def _largest_values(m: MessageDef) -> dict[str, object]:
    """Every field of a message at the top of its range (the largest byte sums)."""
    out: dict[str, object] = {}
    for f in m.fields:
        if f.kind == "text":
            out[f.key] = "~" * (f.size - 1)
        elif f.kind == "float":
            out[f.key] = -1.5e38
        elif f.kind in ("scaled", "bam", "time"):
            out[f.key] = f.min if f.kind == "bam" and f.max_exclusive else f.max
        elif f.allowed is not None:
            out[f.key] = f.allowed[-1][1]
        elif f.bitmask is not None:
            out[f.key] = f.bitmask
        else:
            out[f.key] = f.raw_max
    return out


def test_generated_encoders_append_the_byte_sum_their_props_ask_for() -> None:
    # the generated encoder of each message appends the checksum of Message Properties bits
    # 7-6 (Table B1-5): none, the 2-byte or the 4-byte byte sum of wrapper and payload
    for m in DB:
        values = _largest_values(m)
        plain = encode_datagram(DliMessage(m.type, values, sequence=0xFFFF, source_id=1 << 31))
        for cs, code in ((2, 0x40), (4, 0x80)):
            data = encode_datagram(
                DliMessage(m.type, values, sequence=0xFFFF, source_id=1 << 31), checksum=cs
            )
            body = data[:-cs]
            assert body[:14] == plain[:14] and body[16:] == plain[16:], m.type
            assert body[15] & 0xC0 == code
            assert int.from_bytes(data[-cs:], "big") == sum(body) & (0xFFFF if cs == 2 else -1)
            assert decode_datagram(data)[0].checksum == cs
    # a Message Properties word with the undefined code 11 is not encoded
    with pytest.raises(ValueError, match="code 11"):
        DB.codec(16002).encode_wrapped({"time_stamp": 1.5}, 0xFFFF, 0, 0, 0xC0)


def test_a_database_passed_is_used_even_when_empty() -> None:
    # an empty MessageDatabase is falsy (len 0); it used to be replaced by the packaged table
    from gateway.dli_upload.database import MessageDatabase

    empty = MessageDatabase([])
    msg = DliMessage(16002, {"time_stamp": 1.5})
    with pytest.raises(EncodeError, match="not in the DLI message table"):
        encode_datagram(msg, db=empty)
    data = encode_datagram(msg)
    with pytest.raises(DecodeError, match="unknown message type 16002"):
        decode_datagram(data, db=empty)
    with pytest.raises(DecodeError, match="unknown message type 16002"):
        decode_message(data, db=empty)
    assert decode_datagram(data)[0].fields == {"time_stamp": 1.5}
