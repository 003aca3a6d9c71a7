"""The inserter's output bytes and report, pinned (sha256) on fixed inputs: a refactor of the
insertion path (speed work, issue 11 §5) must write the very same bytes and count the same.

The inputs: the KWIVER corpus files (fixed bytes) and synthetic streams made here (B-frames,
constant bit rate with null packets, two encodes back to back, a noisy bigger picture); their
own sha256 is pinned too, so that an encoder build that makes other bytes is told apart from a
change of the inserter (the case is then skipped, saying so). The cases run through every path
of :func:`insert_klv`: sync / async, replace or keep the input's KLV, a KLV rate, CBR, the
telemetry CSV source, small read blocks (the held PCR interval across blocks), and the streaming
:meth:`KlvInserter.feed` with and without the PSI lookahead.

A digest that changes for a reason (a fix of the output) is re-pinned with
``.venv/bin/python tests/klv/test_st1402_pinned.py`` (it prints the table).
"""

from __future__ import annotations

import functools
import hashlib
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from conftest import CORPORA
from ts_helpers import _DIR, TS0

from gateway.klv.csv_source import (
    csv_packet_source,
    read_telemetry_csv,
    write_telemetry_csv,
)
from gateway.klv.st0601 import encode_packet
from gateway.klv.st1402 import (
    KlvInserter,
    cycle_packets,
    head_metadata_std,
    head_packet_rate,
    insert_klv,
)
from gateway.klv.synth import synth_flight, synth_video
from gateway.klv.ts import PTS_CLOCK, pts_diff


def frame_packet(index: int, pts: int) -> bytes:
    return encode_packet(
        {3: f"F{index}", 5: (index * 7.5) % 360, 13: 50.0 + index * 1e-4, 15: 1000.0 + index},
        timestamp=TS0 + round(pts_diff(pts, 0) * 1e6 / PTS_CLOCK),
    )


def big_packet(index: int, pts: int) -> bytes | None:
    """Every 7th frame a KLV packet of several TS packets (a long mission id), else none."""
    if index % 7:
        return None
    return encode_packet({3: "M" * 120, 10: "P" * 100, 13: 50.0}, timestamp=TS0 + index)


PREPARED = encode_packet(
    {5: 159.97, 13: 60.17, 14: 128.42, 15: 14190.7, 21: 68590.9}, timestamp=TS0
)


def _csv(frames: int) -> Callable[[int, int], bytes]:
    path = _DIR / f"pinned_{frames}.csv"
    if not path.exists():
        write_telemetry_csv(path, synth_flight(frames + 30))
    return csv_packet_source(read_telemetry_csv(path))


# ----------------------------------------------------------------------------- inputs


@functools.cache
def _synth(kind: str) -> bytes:
    path = _DIR / f"pinned_{kind}.ts"
    if not path.exists():
        if kind == "bframes":
            synth_video(path, frames=48, bframes=2, gop=12)
        elif kind == "cbr":
            synth_video(path, frames=40, muxrate=1_500_000)
        elif kind == "noisy":
            synth_video(path, frames=45, width=320, height=240, gop=15, bitrate=2_000_000, noise=24)
        elif kind == "concat":
            a, b = _DIR / "pinned_cat_a.ts", _DIR / "pinned_cat_b.ts"
            synth_video(a, frames=30, codec="h264")
            synth_video(b, frames=30, codec="hevc")
            path.write_bytes(a.read_bytes() + b.read_bytes())
        else:
            raise AssertionError(kind)
    return path.read_bytes()


def _psi_faults(data: bytes) -> bytes:
    """Every third PAT/PMT packet with a CRC byte flipped, every fifth with a pointer_field past
    the packet: repeated tables with faults among them (each one is counted)."""
    from gateway.klv.ts import TS_PACKET_SIZE, packet_pids

    buf = bytearray(data)
    pids = packet_pids(bytes(buf[: len(buf) - len(buf) % TS_PACKET_SIZE]))
    psi = [i for i, p in enumerate(pids.tolist()) if p in (0, 0x1000)]
    for k, i in enumerate(psi):
        at = i * TS_PACKET_SIZE
        if k % 5 == 4 and buf[at + 1] & 0x40:
            buf[at + 4] = 200  # pointer_field past the packet
        elif k % 3 == 2:
            buf[at + 4 + 1 + 3 + ((buf[at + 6] & 0x0F) << 8 | buf[at + 7]) - 1] ^= 0x5A  # CRC
    return bytes(buf)


def _input(name: str) -> bytes:
    if name == "psi_faults":
        return _psi_faults(_input("kwiver_aphill_klv_10s"))
    if name.startswith("kwiver"):
        path = CORPORA / "klv" / f"{name}.ts"
        if not path.is_file():
            pytest.skip(f"corpus file {path} is absent")
        return path.read_bytes()
    return _synth(name)


# ----------------------------------------------------------------------------- cases


def _report(rep: Any) -> str:
    d = rep.to_dict()
    for k in ("source", "output", "elapsed_s", "mb_per_s"):
        d.pop(k, None)
    return json.dumps(d, sort_keys=True, default=str)


def _file(**kw: Any) -> Callable[[bytes, Path], tuple[bytes, str]]:
    def run(data: bytes, tmp: Path) -> tuple[bytes, str]:
        src, out = tmp / "in.ts", tmp / "out.ts"
        src.write_bytes(data)
        source = kw.get("source", "frame")
        pff = {
            "frame": lambda: frame_packet,
            "big": lambda: big_packet,
            "prepared": lambda: cycle_packets([PREPARED]),
            "csv": lambda: _csv(200),
        }[source]()
        args = {k: v for k, v in kw.items() if k != "source"}
        rep = insert_klv(src, out, pff, **args)
        return out.read_bytes(), _report(rep)

    return run


def _feed(step: int, **kw: Any) -> Callable[[bytes, Path], tuple[bytes, str]]:
    def run(data: bytes, tmp: Path) -> tuple[bytes, str]:
        ins = KlvInserter(
            frame_packet,
            rate_hint=head_packet_rate(data),
            metadata_std=head_metadata_std(data),
            **kw,
        )
        out = b"".join(ins.feed(data[i : i + step]) for i in range(0, len(data), step))
        out += ins.feed(b"", final=True)
        return out, _report(ins.finish())

    return run


CASES: dict[str, tuple[str, Callable[[bytes, Path], tuple[bytes, str]]]] = {
    "h264_klv_sync": ("kwiver_h264_klv", _file(mode="sync")),
    "h264_klv_async_keep": ("kwiver_h264_klv", _file(mode="async", replace_existing=False)),
    "h264_klv_sync_chunks": ("kwiver_h264_klv", _file(mode="sync", chunk_packets=61)),
    "aphill_psi_faults_sync": ("psi_faults", _file(mode="sync")),
    "aphill_psi_faults_async": ("psi_faults", _file(mode="async", chunk_packets=50)),
    "h264_no_klv_sync_big": ("kwiver_h264_no_klv", _file(mode="sync", source="big")),
    "h264_no_klv_async_big": ("kwiver_h264_no_klv", _file(mode="async", source="big")),
    "h265_tricky_sync": ("kwiver_h265_tricky_klv", _file(mode="sync")),
    "h265_sync_rate": ("kwiver_h265_klv", _file(mode="sync", rate=7.0)),
    "mpeg2_async_rate": ("kwiver_mpeg2_klv", _file(mode="async", rate=5.0)),
    "mpeg2_sync_prepared": ("kwiver_mpeg2_klv", _file(mode="sync", source="prepared")),
    "aphill_sync_csv": ("kwiver_aphill_klv_10s", _file(mode="sync", source="csv")),
    "aphill_async_prepared": ("kwiver_aphill_klv_10s", _file(mode="async", source="prepared")),
    "aphill_sync_chunks": ("kwiver_aphill_klv_10s", _file(mode="sync", chunk_packets=200)),
    "aphill_feed_sync": ("kwiver_aphill_klv_10s", _feed(1316, mode="sync")),
    "aphill_feed_live": ("kwiver_aphill_klv_10s", _feed(1000, mode="sync", psi_lookahead=False)),
    "bframes_sync": ("bframes", _file(mode="sync")),
    "bframes_sync_chunks": ("bframes", _file(mode="sync", chunk_packets=37)),
    "bframes_async_csv": ("bframes", _file(mode="async", source="csv")),
    "cbr_sync": ("cbr", _file(mode="sync", cbr=True)),
    "cbr_async_big": ("cbr", _file(mode="async", cbr=True, source="big")),
    "cbr_sync_plain": ("cbr", _file(mode="sync")),
    "concat_sync_rate": ("concat", _file(mode="sync", rate=10.0)),
    "concat_async": ("concat", _file(mode="async")),
    "noisy_sync_prepared": ("noisy", _file(mode="sync", source="prepared")),
    "noisy_sync_csv": ("noisy", _file(mode="sync", source="csv", chunk_packets=500)),
    "noisy_async_prepared": ("noisy", _file(mode="async", source="prepared")),
    "noisy_feed_live": ("noisy", _feed(188 * 7, mode="async", psi_lookahead=False)),
}

#: sha256 of each synthetic input (made by this machine's libx264 / libx265 through PyAV)
INPUTS: dict[str, str] = {
    "bframes": "27fba3e506105a9759012f41aa4efc28314fe6438e274581b25c8b7a22ec9924",
    "cbr": "580affcf5f05ff9219557428aac1c058c3ae7ed8711ce85cada7b5d5a94aaa6a",
    "concat": "5a0b60ab2baa809290df02be70149b338ca0cd014e0689abb3a47d56b241010f",
    "noisy": "a15eadaa99e1003aa8124280b1fb20bb5548a72fcb3ea2b86b38c4931f980669",
}

#: case -> (sha256 of the output bytes, sha256 of the report without paths and timings)
PINNED: dict[str, tuple[str, str]] = {
    # (main's output on these too: taken with main's code before the PSI repeat shortcut)
    "aphill_psi_faults_sync": (
        "f0a7f80a3889dab4ff15010fe8211931840ed2929509ae01812e3669d0effc4c",
        "74e4d5e4af4271c8121e3853cdf0678d39df637c1e13a2385b6142a072ddb8ab",
    ),
    "aphill_psi_faults_async": (
        "17adee62af0c50c6075e8c6ad31beafb7df0ea8dbf0d2bf7fcd4ca390d0d2295",
        "4cf418affabffe7f33c271b21cef1b47df8b69b601a5ec6eca25280bcb2bbd29",
    ),
    "aphill_async_prepared": (
        "1b1de1473d133587a97c28da3985d6072ce0e9dae329984ff049318e0f06e603",
        "ff7350c240cc18b9eafcf713cf6e8cd53b014878c4807f612d9e570f365ea5da",
    ),
    "aphill_feed_live": (
        "67ecce899e6992f09b0e1804a67f40ed88c37d5b45835122a78a725d18e244a0",
        "488d79e6950303d65211da5a176c8489e8a681426cf638c055262330caf55db9",
    ),
    "aphill_feed_sync": (
        "f0a7f80a3889dab4ff15010fe8211931840ed2929509ae01812e3669d0effc4c",
        "744020f45bc57c9138a2af92955620cfde33282b4b316ab2c8a80df353bdbe57",
    ),
    "aphill_sync_chunks": (
        "f0a7f80a3889dab4ff15010fe8211931840ed2929509ae01812e3669d0effc4c",
        "744020f45bc57c9138a2af92955620cfde33282b4b316ab2c8a80df353bdbe57",
    ),
    "aphill_sync_csv": (
        "ebfe7758e6d5c145217a8e0bfd9fbb99fa85224326bddd2fb7c4dddfe52cf297",
        "98f599147de4f0b3d07f3692423bc8157ab6ab0140131fac0da3888c674dd5f3",
    ),
    "bframes_async_csv": (
        "5d2907b90b367246913bfe04a2f3f4d31508197720a1a84b6b57d9367406e463",
        "52ef4032e03bd0056059e3a8e8831fb95c206656a654b5a50378415309d58d9b",
    ),
    "bframes_sync": (
        "139de5759e3acc768111e561ee9c73ea2c4065f9a8a8beafe2dbe5dc7518fc17",
        "9f5669eac3507341d91fb1cb2fbb4ab8ed04f8e5f9ffd0e1a1a70956376b240d",
    ),
    "bframes_sync_chunks": (
        "139de5759e3acc768111e561ee9c73ea2c4065f9a8a8beafe2dbe5dc7518fc17",
        "9f5669eac3507341d91fb1cb2fbb4ab8ed04f8e5f9ffd0e1a1a70956376b240d",
    ),
    "cbr_async_big": (
        "615adad3420fac1b12b605caa5069090a2b1a42862ad22e2cbcd58aa6919e3ef",
        "76c27f24027d34d66fd286fed2f694230202d6f94a4aa46e17a2722c3cbf24e4",
    ),
    "cbr_sync": (
        "e2e665878b85f3b9e1da00239c2365099b6abcf5a43949633f9407f95ade8d65",
        "5748ba805f974ab2ebf903b11a25da3990092575ef32526ecc4b615954a613e2",
    ),
    "cbr_sync_plain": (
        "49e717c6640a6e4db922bdd432b19c121355bae94b1a18ac9dbe80f433a07653",
        "133ecf2507aa03e1d0b31d5e86928bf09cf8f27f4efed9381435f526c272c90a",
    ),
    "concat_async": (
        "5ede7c9306ef3470f9a5b0da03591c6401dda74254a586d0c5e7004216898296",
        "ec6e8c3accb10881e7d75ad2a9ca15d1e81c379a455d7664adfb4cfac40b4353",
    ),
    "concat_sync_rate": (
        "b05e8992d258735f626d49bb08c4fc903685dbc84e4ffece78fe999870f26205",
        "4dc53d04b392ca03483f464613abeb4608ebf9e01e45c8608737a5792bfe7f3a",
    ),
    "h264_klv_async_keep": (
        "c14fae6bbddf671a90ec09bca80e61a5e4a6345a348810dc40a33cd96cd68ebc",
        "8203d6b2aff82f7ad491bc91cec57add44b028c05940b7c08e87aa0a87067a94",
    ),
    "h264_klv_sync": (
        "5e60268bc83d0572deea0f094e4b3eceb3428a6dcec8722c73a8a5459704df14",
        "8c72596ce808bb8eda1f7e7e694ed6eed2c89f545b28dea792581f5b869c0cff",
    ),
    "h264_klv_sync_chunks": (
        "5e60268bc83d0572deea0f094e4b3eceb3428a6dcec8722c73a8a5459704df14",
        "8c72596ce808bb8eda1f7e7e694ed6eed2c89f545b28dea792581f5b869c0cff",
    ),
    "h264_no_klv_async_big": (
        "eb5ff1bce08f209e571aafbd8a30d3c7075cc856ec477f3b262535e70dca66be",
        "15fa92d83bfd1ac7dd068175a543d955cc84760598af8c11294b482ae2443275",
    ),
    "h264_no_klv_sync_big": (
        "ae2d1388c8c8beaf447f90b849f53749c2852d4c8643f7367e04781fcdf6b2cf",
        "cdc2937afa9b19356337f11f923fef7fe56e36aba1b3c64e843bf5aa52d1de15",
    ),
    "h265_sync_rate": (
        "230bce0c432025ff355ca53745bef00467d0afdb506749345601c043971df4ae",
        "4e2141d49309f36c05a507dcec91ef8b4a2137ac4b4e80df18759df6293d5835",
    ),
    "h265_tricky_sync": (
        "0d1f9fa485e32f5aabd9feefae5c8da9ae847d78d55a7ce088f777e28db9b885",
        "e9a244d9688954d96fffbd0d15c3c0b66f12a13355e82b4c3617fd9a7de7af08",
    ),
    "mpeg2_async_rate": (
        "1534d89f9732aeb990813105e9b7c5cf81479431d49acc12eb1fdc6c869c6cef",
        "007c94e7d4b35600e84716021018fc53c9e4d86f2a7d3b0325417c9aef2df037",
    ),
    "mpeg2_sync_prepared": (
        "f7dab40af0e7dd324322a149961c7f945f4207a9fc95127433f60d345f27ee1c",
        "15a2f53358d14830ae2e2c9cc7297973faa7a6c7b39187d0e1bf2cc0036c3c7e",
    ),
    "noisy_async_prepared": (
        "8a421450c378f7957e6cc1d1a199397293c870dd8750e62d88fb3a8778a5c025",
        "9d07a437622aecb58be3042f900bb848270550d74afd75b232bad78563784ac1",
    ),
    "noisy_feed_live": (
        "c7cb66ba723899968f4a6829de7ce31ea5163d223c5fc6a223d3eb4d9ffccdfb",
        "f57e35108a05e73de5ef33da983779b4c7c2cbe2cd3e6d52904c4ee720f811ad",
    ),
    "noisy_sync_csv": (
        "f97e73d742ad4b0f7f7d7af4a91c2641a743c539cbcacc20f789a9f0fb43c1ce",
        "369353b1e0c3724107d72254729a1f8be3cb0ff8ad928d7268d63532e2f35598",
    ),
    "noisy_sync_prepared": (
        "19be49ee0e25d53a36080a36a9057b35e75432a28fa28196e9fd9535db06a9da",
        "f6c304e0299c6ad203b6588e76cca7201cdabd724ed5c2ea9c945825d0b33edb",
    ),
}


def _sha(b: bytes | str) -> str:
    return hashlib.sha256(b.encode() if isinstance(b, str) else b).hexdigest()


@pytest.mark.parametrize("case", sorted(CASES))
def test_insertion_output_is_pinned(case: str, tmp_path: Path) -> None:
    name, run = CASES[case]
    data = _input(name)
    if name in INPUTS and _sha(data) != INPUTS[name]:
        pytest.skip(f"synthetic input {name!r} differs from the pinned one (another encoder build)")
    out, report = run(data, tmp_path)
    assert (_sha(out), _sha(report)) == PINNED[case]


if __name__ == "__main__":  # print the tables to pin (run on the code whose output is right)
    import tempfile

    print("INPUTS = {")
    for k in sorted({n for n, _r in CASES.values() if not n.startswith(("kwiver", "psi_"))}):
        print(f"    {k!r}: {_sha(_input(k))!r},")
    print("}\nPINNED = {")
    for case in sorted(CASES):
        name, run = CASES[case]
        with tempfile.TemporaryDirectory() as d:
            out, report = run(_input(name), Path(d))
        print(f"    {case!r}: ({_sha(out)!r}, {_sha(report)!r}),")
    print("}")


def test_short_writes_still_write_everything(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """insert_klv writes its own output file by writev: a short write (a signal, a full pipe)
    goes on where it stopped."""
    import os

    from gateway.klv import st1402

    data = _input("noisy")
    src, ref, out = tmp_path / "in.ts", tmp_path / "ref.ts", tmp_path / "out.ts"
    src.write_bytes(data)
    insert_klv(src, ref, frame_packet, mode="sync")
    real = os.writev
    calls = []

    def short(fd: int, buffers: list[Any]) -> int:
        # half of what was asked (at least one byte), the rest left to the caller
        whole = b"".join(bytes(b) for b in buffers)
        calls.append(len(whole))
        return real(fd, [whole[: max(len(whole) // 2, 1)]])

    monkeypatch.setattr(st1402.os, "writev", short)
    insert_klv(src, out, frame_packet, mode="sync")
    assert calls and out.read_bytes() == ref.read_bytes()
