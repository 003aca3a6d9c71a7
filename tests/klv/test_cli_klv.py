"""`gateway klv insert|dump|check|quicklook` and `gateway publish` from the command line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from conftest import corpus_file
from ts_helpers import pid_packets, pyav_read, synth, video_pid

from gateway.cli import main
from gateway.klv.csv_source import write_telemetry_csv
from gateway.klv.synth import synth_flight


@pytest.fixture()
def inserted(tmp_path: Path) -> Path:
    csv = tmp_path / "t.csv"
    write_telemetry_csv(csv, synth_flight(45))
    out = tmp_path / "out.ts"
    assert main(["klv", "insert", str(synth("h264")), "--klv-from", str(csv), "-o", str(out)]) == 0
    return out


def test_insert_csv_then_check_passes(inserted: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = synth("h264")
    vpid = video_pid(src)
    assert pid_packets(inserted.read_bytes(), vpid) == pid_packets(src.read_bytes(), vpid)
    capsys.readouterr()
    assert main(["klv", "check", str(inserted), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["ok"] and rep["errors"] == 0
    assert rep["summary"]["klv_per_frame"] == 1.0 and rep["summary"]["sync_time_drift_s"] < 0.001


def test_insert_json_report_async_rate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "a.ts"
    pkt = corpus_file("klv", "klvdata_DynamicOnlyMISMMSPacketData.bin")
    code = main(
        [
            "klv",
            "insert",
            str(synth("h264", frames=90)),
            "--klv-from",
            str(pkt),
            "-o",
            str(out),
            "--async",
            "--rate",
            "5",
            "--json",
        ]
    )
    assert code == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["mode"] == "async" and 14 <= rep["klv_packets"] <= 16 and rep["frames"] == 90


def test_dump_ts_and_bin(inserted: Path, capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    assert main(["klv", "dump", str(inserted), "--json", "--limit", "3"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["packets"]) == 3
    first = d["packets"][0]
    assert first["carriage"] == "sync" and first["frame"] == 0 and first["pts"] is not None
    assert first["packet"]["checksum_ok"]
    tags = {it["tag"] for it in first["packet"]["items"]}
    assert {2, 13, 14, 23, 24, 65, 1} <= tags
    assert main(["klv", "dump", str(corpus_file("klv", "kwiver_test_klv_0601_all_tags.bin"))]) == 0
    out = capsys.readouterr().out
    assert out.startswith("#0 packet at byte 0: 978 B")


def test_check_fails_on_a_stream_without_klv(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["klv", "check", str(synth("h264"))]) == 1
    assert "no KLV stream" in capsys.readouterr().out


def test_check_real_stream(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["klv", "check", str(corpus_file("klv", "kwiver_h264_klv.ts"))]) == 0
    assert "OK" in capsys.readouterr().out


def test_quicklook_cli(inserted: Path, tmp_path: Path) -> None:
    png = tmp_path / "q.png"
    assert main(["klv", "quicklook", str(inserted), "-o", str(png), "--frames", "3"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_input_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("time,lat\n0,91\n")
    assert (
        main(
            [
                "klv",
                "insert",
                str(synth("h264")),
                "--klv-from",
                str(bad),
                "-o",
                str(tmp_path / "o.ts"),
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert "bad.csv:2:2" in err and "range" in err
    assert main(["klv", "dump", str(tmp_path / "missing.ts")]) == 1


@pytest.mark.network
def test_publish_cli(capsys: pytest.CaptureFixture[str]) -> None:
    from gateway.klv.publish import UdpReceiver

    data = synth("h264", frames=30).read_bytes()
    with UdpReceiver(timeout=10, idle_timeout=0.5) as rx:
        code = main(
            [
                "publish",
                str(synth("h264", frames=30)),
                "--to",
                f"udp://127.0.0.1:{rx.port}",
                "--speed",
                "4",
                "--json",
            ]
        )
        rx.wait(5)
    assert code == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["bytes"] == len(data) and rx.data() == data


def test_help(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["klv", "--help"], ["klv", "insert", "--help"], ["publish", "--help"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 0
    assert "--klv-from" in capsys.readouterr().out


def test_synth_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, csv = tmp_path / "s.ts", tmp_path / "s.csv"
    assert (
        main(
            [
                "klv",
                "synth",
                str(out),
                "--frames",
                "20",
                "--size",
                "160x120",
                "--csv",
                str(csv),
                "--json",
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert d["frames"] == 20 and out.stat().st_size > 0 and csv.read_text().startswith("time,")
    assert main(["klv", "synth", str(out), "--size", "big"]) == 1


@pytest.mark.network
def test_receive_cli_decodes_what_publish_sends(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import socket
    import threading
    import time

    from gateway.klv.publish import publish

    csv = tmp_path / "t.csv"
    write_telemetry_csv(csv, synth_flight(30))
    ts = tmp_path / "k.ts"
    assert (
        main(
            ["klv", "insert", str(synth("h264", frames=30)), "--klv-from", str(csv), "-o", str(ts)]
        )
        == 0
    )
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()

    def send_when_bound() -> None:
        # publish only once the receiver holds the port (a fixed head start loses the first
        # datagrams when the receiver's start-up takes longer on a loaded machine)
        # (read from the kernel's socket table: a probe socket bound to the port to test it
        # could hold it just when the receiver binds, which then fails: seen in CI)
        deadline = time.monotonic() + 10
        suffix = f":{port:04X}"
        while time.monotonic() < deadline:
            try:
                with open("/proc/net/udp") as f:
                    rows = [r.split() for r in f.read().splitlines()[1:]]
            except OSError:  # no such table here: a head start instead
                time.sleep(1.0)
                break
            if any(len(r) > 1 and r[1].endswith(suffix) for r in rows):
                break
            time.sleep(0.02)
        publish(ts, f"udp://127.0.0.1:{port}", speed=4)

    sender = threading.Thread(target=send_when_bound)
    sender.start()
    capsys.readouterr()
    code = main(
        [
            "klv",
            "receive",
            "--from",
            f"udp://127.0.0.1:{port}",
            "--timeout",
            "10",
            "--idle",
            "3",
            "-o",
            str(tmp_path / "got.ts"),
            "--json",
        ]
    )
    sender.join()
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    assert d["klv_decoded"] == 30 and d["klv_bad"] == 0 and d["video_frames"] == 30
    assert (tmp_path / "got.ts").read_bytes() == ts.read_bytes()


def test_insert_bin_once_vs_cycled(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from gateway.klv.st0601 import encode_packet

    pk = tmp_path / "p.bin"
    pk.write_bytes(
        b"".join(encode_packet({3: f"P{i}"}, timestamp=1_000_000 + i) for i in range(10))
    )
    for flag, want in (([], 45), (["--once"], 10)):
        out = tmp_path / "o.ts"
        capsys.readouterr()
        assert (
            main(
                [
                    "klv",
                    "insert",
                    str(synth("h264")),
                    "--klv-from",
                    str(pk),
                    "-o",
                    str(out),
                    "--json",
                    *flag,
                ]
            )
            == 0
        )
        assert json.loads(capsys.readouterr().out)["klv_packets"] == want


def _nadir_csv(path: Path, *, frame_centre: bool = False) -> Path:
    """Two rows, 1 s apart, sensor straight down from 1100 m: no geometry columns unless
    ``frame_centre`` (then a frame centre deliberately off the nadir)."""
    head = "time,lat,lon,alt,heading,pitch,roll,sensor_az,sensor_el,sensor_roll,hfov,vfov"
    head += ",mission,platform,sensor"
    rows = [
        "2026-12-13T12:00:00Z,45.0,7.0,1100,0,0,0,0,-90,0,20,15,M1,UAV,EO",
        "2026-12-13T12:00:01Z,45.001,7.0,1100,0,0,0,0,-90,0,20,15,M1,UAV,EO",
    ]
    if frame_centre:
        head += ",frame_lat,frame_lon,frame_elev"
        rows = [r + ",45.01,7.01,50" for r in rows]
    path.write_text("\n".join([head, *rows]) + "\n")
    return path


def test_insert_telemetry_csv_computes_missing_geometry(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from gateway.klv.st0601 import decode_packet
    from gateway.klv.st1402 import read_klv

    csv = _nadir_csv(tmp_path / "t.csv")
    video = synth("h264", frames=30)
    geo, plain = tmp_path / "geo.ts", tmp_path / "plain.ts"
    args = ["--terrain", "100", "--classification", "NATO RESTRICTED"]
    assert main(["klv", "insert", str(video), "--telemetry", str(csv), "-o", str(geo), *args]) == 0
    assert main(["klv", "insert", str(video), "--klv-from", str(csv), "-o", str(plain)]) == 0
    vpid = video_pid(video)
    assert pid_packets(geo.read_bytes(), vpid) == pid_packets(video.read_bytes(), vpid)
    units = read_klv(geo).units
    assert len(units) == 30
    first, mid = decode_packet(units[0].data), decode_packet(units[15].data)
    # straight down: the frame centre is the nadir; the sensor is 1100 m MSL = 1100 + N above
    # the ellipsoid, the terrain 100 m above the ellipsoid (issue 16: N from the geoid model)
    from gateway.terrain import default_geoid

    rng = 1000.0 + default_geoid().undulation(45.0, 7.0)
    assert first[23] == pytest.approx(45.0, abs=1e-5) and first[24] == pytest.approx(7.0, abs=1e-5)
    assert mid[23] == pytest.approx(45.0005, abs=2e-5)  # 0.5 s: half way between the rows
    assert first[21] == pytest.approx(rng, abs=1.0)
    assert first[22] == pytest.approx(2 * rng * math.tan(math.radians(10.0)), rel=1e-3)
    assert {26, 27, 32, 33} <= {it.tag for it in first.items}  # corners of the computed centre
    assert first[48].classification.name == "RESTRICTED"
    av_seen = pyav_read(geo)  # libavformat sees the KLV stream, every packet and every frame
    assert av_seen["types"] == ["video", "data"] and av_seen["data_packets"] == 30
    assert av_seen["decoded_frames"] == 30
    assert [decode_packet(b)[23] for b in av_seen["data_payloads"]] == [  # type: ignore[union-attr]
        decode_packet(u.data)[23] for u in units
    ]
    capsys.readouterr()
    assert main(["klv", "check", str(geo)]) == 0
    # --klv-from encodes the CSV as it is: no frame centre, so ST 0902's minimum set is missing
    assert 23 not in {it.tag for it in decode_packet(read_klv(plain).units[0].data).items}
    capsys.readouterr()
    assert main(["klv", "check", str(plain)]) == 1
    assert "missing tags: 21, 22|96, 23, 24, 25|78 " in capsys.readouterr().out


def test_insert_telemetry_csv_keeps_the_given_frame_centre(tmp_path: Path) -> None:
    from gateway.klv.st0601 import decode_packet
    from gateway.klv.st1402 import read_klv

    csv = _nadir_csv(tmp_path / "t.csv", frame_centre=True)
    out = tmp_path / "o.ts"
    assert (
        main(
            [
                "klv",
                "insert",
                str(synth("h264", frames=30)),
                "--telemetry",
                str(csv),
                "-o",
                str(out),
            ]
        )
        == 0
    )
    p = decode_packet(read_klv(out).units[0].data)
    assert p[23] == pytest.approx(45.01, abs=1e-6) and p[24] == pytest.approx(7.01, abs=1e-6)
    assert p[25] == pytest.approx(50.0, abs=0.5)
    assert 26 not in {it.tag for it in p.items}  # corners only around a computed centre


def test_insert_telemetry_refuses_other_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # --telemetry is a DLI recording or a telemetry CSV: a .bin of KLV packets is --klv-from's
    pkt = corpus_file("klv", "klvdata_DynamicOnlyMISMMSPacketData.bin")
    out = tmp_path / "o.ts"
    rc = main(["klv", "insert", str(synth("h264")), "--telemetry", str(pkt), "-o", str(out)])
    assert rc != 0 and not out.exists()
    err = capsys.readouterr().err
    assert "unknown telemetry file type" in err and ".bin" in err


def test_dump_json_of_kwiver_stream_matches_its_expected_json(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # `klv dump --json` (not just the library) gives KWIVER's published frame and values
    import zlib

    ts = corpus_file("klv", "kwiver_h264_klv.ts")
    exp = json.loads(
        zlib.decompress(corpus_file("klv", "kwiver_video_stream_klv.json.zz").read_bytes())
    )
    capsys.readouterr()
    assert main(["klv", "dump", str(ts), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["packets"]
    assert len(rows) == len(exp)
    checked = 0
    for row, e in zip(rows, exp, strict=True):
        assert row["frame"] + 1 == e["frame"] and row["packet"]["checksum_ok"]
        ours = {it["tag"]: it["value"] for it in row["packet"]["items"]}
        for it in e["value"]:
            tag = it["key"].get("integer")
            if tag not in (2, 3, 5, 6, 7, 13, 14, 15, 16, 23, 24, 65):
                continue
            v = it["value"]
            want = v["value"] if isinstance(v, dict) and "value" in v else v
            if isinstance(want, float):
                assert ours[tag] == pytest.approx(want, rel=1e-9, abs=1e-9), tag
            else:
                assert ours[tag] == want, tag
            checked += 1
    assert checked >= 10 * len(exp)
