"""``gateway dli decode|encode|messages|wireshark-dissector``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gateway.cli import main
from gateway.dli_upload.codec import DliMessage, encode_datagram

from .test_codec import WP_VALUES

GRAM = encode_datagram(
    [DliMessage(13002, WP_VALUES, ack_requested=True, source_id=0x1B200001), DliMessage(16002)],
    checksum=2,
)


def _json(capsys: pytest.CaptureFixture[str]) -> object:
    return json.loads(capsys.readouterr().out)


def test_decode_hex_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["dli", "decode", GRAM.hex(), "--json"]) == 0
    (g,) = _json(capsys)  # type: ignore[misc]
    assert g["bytes"] == len(GRAM)
    m0, m1 = g["messages"]
    assert m0["type"] == 13002 and m0["name"] == "AV Position Waypoint"
    assert m0["source_id"] == "0x1B200001" and m0["ack_requested"] is True
    assert m0["fields"]["waypoint_to_altitude"] == pytest.approx(150.0)
    assert m0["labels"]["waypoint_altitude_type"] == "WGS-84"
    assert m0["times"]["time_stamp"] == "2024-01-01T00:00:00Z"
    assert m1["type"] == 16002 and m1["fields"] == {}


def test_decode_text_output_and_spaced_hex(capsys: pytest.CaptureFixture[str]) -> None:
    spaced = " ".join(f"{b:02x}" for b in GRAM)
    assert main(["dli", "decode", spaced]) == 0
    out = capsys.readouterr().out
    assert "#13002 AV Position Waypoint" in out
    assert "51.5000000 deg" in out and "(WGS-84)" in out


def test_decode_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    raw = tmp_path / "d.bin"
    raw.write_bytes(GRAM)
    assert main(["dli", "decode", str(raw), "--json"]) == 0
    assert len(_json(capsys)) == 1  # type: ignore[arg-type]
    lines = tmp_path / "d.hex"
    lines.write_text(GRAM.hex() + "\n\n" + GRAM.hex().upper() + "\n", encoding="ascii")
    assert main(["dli", "decode", str(lines), "--json"]) == 0
    doc = _json(capsys)
    assert [g["source"] for g in doc] == [f"{lines}:1", f"{lines}:3"]  # type: ignore[union-attr]


def test_decode_errors_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    bad = bytearray(GRAM)
    bad[20] ^= 0xFF  # breaks the checksum of the first message
    assert main(["dli", "decode", bad.hex()]) == 1
    err = capsys.readouterr().err
    assert "bad checksum" in err and "byte" in err
    assert main(["dli", "decode", bad.hex(), "--lenient", "--json"]) == 1
    (g,) = _json(capsys)  # type: ignore[misc]
    first, second = g["messages"]
    assert "bad checksum" in first["error"] and first["fields"] == {}
    assert second["type"] == 16002 and "error" not in second
    truncated = GRAM[:-3].hex()
    assert main(["dli", "decode", truncated, "--lenient", "--json"]) == 1
    (g,) = _json(capsys)  # type: ignore[misc]
    assert g["error"]["field"] == "message_length"
    assert main(["dli", "decode", "not-hex-zz"]) == 1
    assert "neither a file nor hex" in capsys.readouterr().err


def test_encode(capsys: pytest.CaptureFixture[str]) -> None:
    doc = json.dumps(
        {
            "type": 13000,
            "fields": {"mission_id": "M1", "mission_plan_mode": 2},
            "dest_id": "0x1B000001",
        }
    )
    assert main(["dli", "encode", doc, "--checksum", "4"]) == 0
    data = bytes.fromhex(capsys.readouterr().out.strip())
    assert data[8:12] == bytes.fromhex("1B000001")
    assert main(["dli", "decode", data.hex(), "--json"]) == 0
    (g,) = _json(capsys)  # type: ignore[misc]
    assert g["messages"][0]["fields"] == {"mission_id": "M1", "mission_plan_mode": 2}
    assert g["messages"][0]["checksum"] == 4
    bad = json.dumps({"type": 13000, "fields": {"mission_plan_mode": 9}})
    assert main(["dli", "encode", bad]) == 1
    assert "mission_plan_mode" in capsys.readouterr().err


def test_messages(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["dli", "messages", "--json"]) == 0
    rows = _json(capsys)
    assert {r["type"] for r in rows} >= {13000, 13002, 14000, 4000}  # type: ignore[union-attr]
    assert main(["dli", "messages", "13002", "--json"]) == 0
    m = _json(capsys)
    assert m["pv_bytes"] == 3 and len(m["fields"]) == 16  # type: ignore[index]
    assert main(["dli", "messages", "AV Route"]) == 0
    out = capsys.readouterr().out
    assert "route_id" in out and "c33" in out and "decision" in out
    assert main(["dli", "messages"]) == 0
    assert "Mission Upload Command" in capsys.readouterr().out
    assert main(["dli", "messages", "99999"]) == 1


def test_wireshark_dissector(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["dli", "wireshark-dissector", "--port", "5000"]) == 0
    lua = capsys.readouterr().out
    assert lua.startswith("-- STANAG 4586") and 'Proto("stanag4586"' in lua
    out = tmp_path / "s.lua"
    assert main(["dli", "wireshark-dissector", "-o", str(out)]) == 0
    assert out.read_text(encoding="utf-8").count("stanag4586.m13002.") >= 16


def test_decode_pcap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from gateway.dli_upload.wireshark import pcap_bytes

    cap = tmp_path / "c.pcap"
    cap.write_bytes(pcap_bytes([GRAM, GRAM], port=4586))
    assert main(["dli", "decode", str(cap), "--json"]) == 0
    doc = _json(capsys)
    assert [g["source"] for g in doc] == [f"{cap}#1", f"{cap}#2"]  # type: ignore[union-attr]
    assert doc[0]["messages"][0]["type"] == 13002  # type: ignore[index]
    assert main(["dli", "decode", str(cap), "--port", "1", "--json"]) == 0
    assert _json(capsys) == []
