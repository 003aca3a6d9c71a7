"""The quicklook PNG: sampled frames with their telemetry, and the track panel."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from ts_helpers import synth

from gateway.errors import ValidationError
from gateway.klv.csv_source import csv_packet_source, read_telemetry_csv, write_telemetry_csv
from gateway.klv.quicklook import TILE_W, TRACK_W, quicklook
from gateway.klv.st1402 import insert_klv
from gateway.klv.synth import synth_flight


def test_quicklook_draws_frames_and_track(tmp_path: Path) -> None:
    import cv2

    csv = tmp_path / "t.csv"
    write_telemetry_csv(csv, synth_flight(45))
    out = tmp_path / "k.ts"
    insert_klv(synth("h264"), out, csv_packet_source(read_telemetry_csv(csv)))
    png = tmp_path / "q.png"
    info = quicklook(out, png, frames=4)
    assert info["sampled_frames"] == [0, 15, 29, 44]
    assert info["frames_with_klv"] == info["sampled_frames"]
    assert info["track_points"] == 45 and info["frame_centre_points"] == 45
    img = cv2.imread(str(png))
    assert img.shape[1] == 3 * TILE_W + TRACK_W == info["width"]
    panel = img[:, 3 * TILE_W :]
    # the track is drawn: blue (sensor) and red (frame centre) pixels on the light panel
    blue = (panel[:, :, 0] > 150) & (panel[:, :, 2] < 80)
    red = (panel[:, :, 2] > 150) & (panel[:, :, 0] < 80)
    assert blue.sum() > 20 and red.sum() > 5


def test_quicklook_without_klv(tmp_path: Path) -> None:
    info = quicklook(synth("h264"), tmp_path / "q.png", frames=2)
    assert info["frames_with_klv"] == [] and info["track_points"] == 0
    assert (tmp_path / "q.png").stat().st_size > 1000


def test_quicklook_rejects_non_video(tmp_path: Path) -> None:
    bad = tmp_path / "x.ts"
    bad.write_bytes(np.zeros(188 * 4, np.uint8).tobytes())
    with pytest.raises(ValidationError):
        quicklook(bad, tmp_path / "q.png")
