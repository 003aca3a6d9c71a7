"""A quicklook PNG of a STANAG 4609 stream: sampled frames (decoded with PyAV) with the KLV
telemetry of each drawn on it, next to a map panel of the sensor track and the frame-centre
track (OpenCV drawing)."""

from __future__ import annotations

import math
import os
from bisect import bisect_right
from typing import Any, cast

import numpy as np

from gateway.errors import ValidationError

from .st1402 import read_klv

TILE_W = 320
TRACK_W = 360


def _telemetry_by_pts(path: str) -> tuple[list[int], list[dict[int, Any]], Any]:
    """(sorted video PTS, telemetry dict per entry) of the ST 0601 packets of the stream."""
    from gateway.errors import GatewayError

    from .st0601 import decode_packet

    r = read_klv(path)
    pairs: list[tuple[int, dict[int, Any]]] = []
    for u in r.units:
        if u.video_pts is None:
            continue
        try:
            p = decode_packet(u.data, strict=False)
        except GatewayError:
            continue
        vals = {}
        for t in (2, 3, 4, 5, 13, 14, 15, 16, 18, 19, 21, 23, 24):
            v = p.get(t)
            if v is not None and (isinstance(v, int | float | str)):
                vals[t] = v
        pairs.append((u.video_pts, vals))
    pairs.sort(key=lambda x: x[0])
    return [p for p, _ in pairs], [v for _, v in pairs], r


def _fmt(vals: dict[int, Any]) -> list[str]:
    from datetime import UTC, datetime

    lines = []
    if 2 in vals:
        dt = datetime.fromtimestamp(vals[2] / 1e6, UTC)
        lines.append(dt.strftime("%Y-%m-%d %H:%M:%S.%f")[:-3] + "Z")
    if 13 in vals and 14 in vals:
        lines.append(f"SEN {vals[13]:.5f} {vals[14]:.5f}")
    alt = f"ALT {vals[15]:.0f} m" if 15 in vals else ""
    hdg = f"HDG {vals[5]:.1f}" if 5 in vals else ""
    if alt or hdg:
        lines.append(f"{alt} {hdg}".strip())
    if 23 in vals and 24 in vals:
        lines.append(f"FC  {vals[23]:.5f} {vals[24]:.5f}")
    if 16 in vals:
        sr = f" SR {vals[21]:.0f} m" if 21 in vals else ""
        lines.append(f"HFOV {vals[16]:.1f}{sr}")
    return lines


def _text(img: np.ndarray, lines: list[str], x: int, y: int, scale: float = 0.4) -> None:
    import cv2

    for k, line in enumerate(lines):
        yy = y + int(k * 16 * scale / 0.4)
        for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1)):  # a dark outline, same glyph advance
            cv2.putText(
                img,
                line,
                (x + dx, yy + dy),
                cv2.FONT_HERSHEY_SIMPLEX,
                scale,
                (0, 0, 0),
                1,
                cv2.LINE_AA,
            )
        cv2.putText(
            img, line, (x, yy), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA
        )


def quicklook(
    src: str | os.PathLike[str], dst: str | os.PathLike[str], *, frames: int = 6, cols: int = 3
) -> dict[str, Any]:
    """Write the quicklook PNG; returns what it drew."""
    import av
    import cv2

    path = os.fspath(src)
    pts_list, tele, reading = _telemetry_by_pts(path)
    total = len(reading.frames)
    if total == 0:
        raise ValidationError(
            "no video frames in the stream",
            source=path,
            field="video",
            expected=">= 1 frame",
            got=0,
        )
    want = max(1, min(frames, total))
    targets = sorted({round(i * (total - 1) / max(want - 1, 1)) for i in range(want)})
    tiles: list[tuple[int, np.ndarray, dict[int, Any]]] = []
    with av.open(path) as c:
        vs = next((s for s in c.streams if s.type == "video"), None)
        if vs is None:
            raise ValidationError("PyAV finds no video stream", source=path, field="video")
        tset = set(targets)
        for k, fr in enumerate(c.decode(vs)):
            if k in tset:
                img = cast("av.VideoFrame", fr).to_ndarray(format="bgr24")
                h, w = img.shape[:2]
                img = cv2.resize(
                    img, (TILE_W, max(int(h * TILE_W / w), 1)), interpolation=cv2.INTER_AREA
                )
                vals: dict[int, Any] = {}
                if pts_list and fr.pts is not None:
                    # the metadata of this frame: same PTS, else the latest before it
                    i = bisect_right(pts_list, int(fr.pts)) - 1
                    if i >= 0:
                        vals = tele[i]
                tiles.append((k, img, vals))
            if k >= targets[-1]:
                break
    if not tiles:
        raise ValidationError("PyAV decoded no frame", source=path, field="video")
    th = max(t[1].shape[0] for t in tiles)
    for idx, (k, img, vals) in enumerate(tiles):
        if img.shape[0] < th:
            img = np.vstack([img, np.zeros((th - img.shape[0], TILE_W, 3), np.uint8)])
        lines = [f"frame {k}", *_fmt(vals)] if vals else [f"frame {k}", "no KLV"]
        _text(img, lines, 4, max(th - 16 * len(lines) + 8, 14))
        tiles[idx] = (k, img, vals)
    ncols = min(cols, len(tiles))
    nrows = math.ceil(len(tiles) / ncols)
    grid = np.zeros((nrows * th, ncols * TILE_W, 3), np.uint8)
    for idx, (_k, img, _v) in enumerate(tiles):
        row, col = divmod(idx, ncols)
        grid[row * th : (row + 1) * th, col * TILE_W : (col + 1) * TILE_W] = img
    # the track panel
    H = max(grid.shape[0], 240)
    panel = np.full((H, TRACK_W, 3), 245, np.uint8)
    sen = np.array([(v[13], v[14]) for v in tele if 13 in v and 14 in v], dtype=np.float64)
    fc = np.array([(v[23], v[24]) for v in tele if 23 in v and 24 in v], dtype=np.float64)
    pts_all = (
        np.vstack([a for a in (sen, fc) if a.size]) if (sen.size or fc.size) else np.zeros((0, 2))
    )
    cv2.putText(
        panel,
        "track: sensor (blue), frame centre (red)",
        (6, 16),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.4,
        (40, 40, 40),
        1,
        cv2.LINE_AA,
    )
    if pts_all.shape[0]:
        lat0, lat1 = pts_all[:, 0].min(), pts_all[:, 0].max()
        lon0, lon1 = pts_all[:, 1].min(), pts_all[:, 1].max()
        coslat = max(math.cos(math.radians((lat0 + lat1) / 2)), 1e-6)
        span = max((lon1 - lon0) * coslat, lat1 - lat0, 1e-9)
        m, top = 24, 60
        avail_w, avail_h = TRACK_W - 2 * m, H - top - m
        scale = min(avail_w, avail_h) / span
        ox = m + (avail_w - (lon1 - lon0) * coslat * scale) / 2
        oy = top + (avail_h - (lat1 - lat0) * scale) / 2

        def xy(lat: float, lon: float) -> tuple[int, int]:
            return (int(ox + (lon - lon0) * coslat * scale), int(oy + (lat1 - lat) * scale))

        for arr, color in ((sen, (200, 80, 0)), (fc, (0, 0, 220))):
            if arr.shape[0] > 1:
                poly = np.array([xy(a, b) for a, b in arr], np.int32)
                cv2.polylines(panel, [poly], False, color, 1, cv2.LINE_AA)
            if arr.shape[0]:
                cv2.circle(panel, xy(*arr[-1]), 4, color, -1)
        for k, _img, vals in tiles:
            if 23 in vals and 24 in vals:
                p = xy(vals[23], vals[24])
                cv2.putText(
                    panel,
                    str(k),
                    (p[0] + 4, p[1] - 4),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    0.35,
                    (0, 0, 120),
                    1,
                    cv2.LINE_AA,
                )
        for k, line in enumerate([f"lat {lat0:.4f}..{lat1:.4f}", f"lon {lon0:.4f}..{lon1:.4f}"]):
            cv2.putText(
                panel,
                line,
                (6, 32 + 14 * k),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.35,
                (60, 60, 60),
                1,
                cv2.LINE_AA,
            )
    else:
        cv2.putText(
            panel,
            "no position in the KLV",
            (6, 40),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (0, 0, 200),
            1,
            cv2.LINE_AA,
        )
    if grid.shape[0] < H:
        grid = np.vstack([grid, np.zeros((H - grid.shape[0], grid.shape[1], 3), np.uint8)])
    out = np.hstack([grid, panel])
    dst_path = os.fspath(dst)
    if not cv2.imwrite(dst_path, out):
        raise ValidationError("could not write the PNG", source=dst_path, field="output")
    return {
        "source": path,
        "output": dst_path,
        "width": int(out.shape[1]),
        "height": int(out.shape[0]),
        "sampled_frames": [k for k, _i, _v in tiles],
        "frames_with_klv": [k for k, _i, v in tiles if v],
        "track_points": int(sen.shape[0]),
        "frame_centre_points": int(fc.shape[0]),
    }


__all__ = ["quicklook"]
