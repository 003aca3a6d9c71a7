"""Property tests: any bytes are demuxed (faults counted) or rejected with the project's own
errors; damaged streams never stop insertion."""

from __future__ import annotations

import contextlib
import io
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from ts_helpers import synth

from gateway.errors import GatewayError, ValidationError
from gateway.klv.conformance import check_stream
from gateway.klv.st1402 import KlvAssembler, insert_klv, parse_au_cells, read_klv
from gateway.klv.ts import (
    ErrorLog,
    SectionAssembler,
    TsDemuxer,
    check_section,
    decode_timestamp,
    parse_descriptors,
    parse_pat,
    parse_pes_header,
    parse_pmt,
    split_packets,
)

SMALL = synth("h264", frames=10)
BASE = SMALL.read_bytes()
#: GATEWAY_FUZZ_EXAMPLES=2000 for a long run
FUZZ = settings(
    max_examples=int(os.environ.get("GATEWAY_FUZZ_EXAMPLES", "60")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)


@FUZZ
@given(st.binary(max_size=4000))
def test_demux_arbitrary_bytes(data: bytes) -> None:
    dem = TsDemuxer(video_payload=True).feed_bytes(data)
    assert dem.packets == len(split_packets(data)[0].data) // 188
    read_klv(data)
    rep = check_stream(data)
    assert not rep.ok or rep.summary.get("klv_streams")


@FUZZ
@given(st.binary(max_size=400))
def test_parsers_raise_only_project_errors(data: bytes) -> None:
    for fn in (
        parse_pes_header,
        parse_au_cells,
        parse_descriptors,
        decode_timestamp,
        check_section,
        lambda b: parse_pat(b),
        lambda b: parse_pmt(b, 0x100),
    ):
        with contextlib.suppress(GatewayError):
            fn(data)
    errs = ErrorLog()
    SectionAssembler().push(data, True, 0, errs, 0x100)
    KlvAssembler().push(data, errs, offset=0, pid=1)


@st.composite
def damaged(draw: st.DrawFn) -> bytes:
    data = bytearray(BASE)
    for _ in range(draw(st.integers(1, 12))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "zero188"]))
        i = draw(st.integers(0, len(data) - 1))
        if op == "flip":
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=300))
        elif op == "delete":
            del data[i : i + draw(st.integers(1, 400))]
        else:
            data[i : i + 188] = bytes(min(188, len(data) - i))
        if not data:
            data = bytearray(b"\x47")
    cut = draw(st.integers(len(data) // 2, len(data)))
    return bytes(data[:cut])


@FUZZ
@given(damaged(), st.sampled_from(["sync", "async"]), st.booleans())
def test_insertion_survives_damage(data: bytes, mode: str, cbr: bool) -> None:
    out = io.BytesIO()
    try:
        rep = insert_klv(
            io.BytesIO(data),
            out,
            lambda i, pts: b"\x06\x0e\x2b\x34" + bytes(13),
            mode=mode,
            cbr=cbr,
        )  # type: ignore[arg-type]
    except ValidationError as exc:  # only when no video is left to attach to
        assert "no video" in str(exc)
        return
    assert len(out.getvalue()) % 188 == 0
    assert rep.output_packets == len(out.getvalue()) // 188
    # our output is itself a clean stream apart from what the input's damage carried over
    TsDemuxer().feed_bytes(out.getvalue())
    check_stream(out.getvalue())


@FUZZ
@given(st.lists(st.integers(1, 3000), min_size=1, max_size=40), st.booleans())
def test_feed_any_split_equals_one_shot(sizes: list[int], cbr: bool) -> None:
    from gateway.klv.st1402 import KlvInserter

    def src(i: int, pts: int) -> bytes:
        return b"\x06\x0e\x2b\x34" + bytes(12) + bytes((1, i & 0xFF))

    whole = KlvInserter(src, cbr=cbr)
    expected = whole.feed(BASE, final=True)
    ins = KlvInserter(src, cbr=cbr)
    out = []
    pos = 0
    k = 0
    while pos < len(BASE):
        n = sizes[k % len(sizes)]
        out.append(ins.feed(BASE[pos : pos + n]))
        pos += n
        k += 1
    out.append(ins.feed(b"", final=True))
    assert b"".join(out) == expected
    assert ins.finish().klv_packets == whole.finish().klv_packets == 10
