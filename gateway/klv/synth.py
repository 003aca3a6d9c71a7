"""Synthetic motion imagery and telemetry, for tests and the demo (nothing is downloaded).

:func:`synth_video` draws frames with OpenCV (a moving scene, the frame number, a crosshair)
and encodes them through PyAV (libx264 / libx265 / mpeg2video) into an MPEG-TS file, with an
optional FFmpeg-written KLV data stream (asynchronous, stream_id 0xFC with PTS: what real
FFmpeg-based writers produce). :func:`synth_flight` makes matching telemetry rows (an orbit
around a target, the sensor on it) for :mod:`gateway.klv.csv_source`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from fractions import Fraction
from typing import Any, cast

import numpy as np

from gateway.errors import ValidationError

from .frame_geometry import euler_321, geodetic_to_ecef, ned_to_ecef_matrix

CODECS = {"h264": "libx264", "hevc": "libx265", "h265": "libx265", "mpeg2": "mpeg2video"}


@dataclass(slots=True)
class SynthInfo:
    path: str
    frames: int
    width: int
    height: int
    fps: float
    codec: str
    klv_packets: int = 0
    pts: list[int] = field(default_factory=list)  #: 90 kHz PTS of every frame, as muxed

    @property
    def duration_s(self) -> float:
        return self.frames / self.fps


def draw_frame(
    index: int,
    width: int,
    height: int,
    *,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """One BGR frame: a scrolling gradient, a moving box, the frame number and a crosshair."""
    import cv2

    x = np.arange(width, dtype=np.float32)
    y = np.arange(height, dtype=np.float32)[:, None]
    shift = index * 2.0
    b = (127 + 100 * np.sin((x + shift) / 17.0)) * np.ones_like(y)
    g = (127 + 100 * np.cos((y + shift) / 13.0)) * np.ones_like(x)
    r = np.full((height, width), 60 + (index * 5) % 120, np.float32)
    img = np.dstack([b, g, r]).clip(0, 255).astype(np.uint8)
    if noise and rng is not None:
        img = np.clip(
            img.astype(np.int16)
            + rng.integers(-int(noise), int(noise) + 1, img.shape, dtype=np.int16),
            0,
            255,
        ).astype(np.uint8)
    bw = max(width // 8, 4)
    bx = int((index * 3) % max(width - bw, 1))
    by = int(height / 2 + height / 4 * math.sin(index / 10))
    cv2.rectangle(
        img,
        (bx, max(by - bw // 2, 0)),
        (bx + bw, min(by + bw // 2, height - 1)),
        (255, 255, 255),
        -1,
    )
    cx, cy = width // 2, height // 2
    cv2.line(img, (cx - 8, cy), (cx + 8, cy), (0, 0, 255), 1)
    cv2.line(img, (cx, cy - 8), (cx, cy + 8), (0, 0, 255), 1)
    scale = max(height / 240.0, 0.35)
    cv2.putText(
        img,
        f"{index:05d}",
        (4, int(16 * scale * 2)),
        cv2.FONT_HERSHEY_SIMPLEX,
        scale,
        (0, 0, 0),
        2,
        cv2.LINE_AA,
    )
    cv2.putText(
        img,
        f"{index:05d}",
        (4, int(16 * scale * 2)),
        cv2.FONT_HERSHEY_SIMPLEX,
        scale,
        (255, 255, 255),
        1,
        cv2.LINE_AA,
    )
    return img


def synth_video(
    path: str | os.PathLike[str],
    *,
    frames: int = 60,
    width: int = 160,
    height: int = 120,
    fps: int = 30,
    codec: str = "h264",
    gop: int = 15,
    bframes: int = 0,
    bitrate: int | None = None,
    noise: float = 0.0,
    klv: Callable[[int], bytes | None] | None = None,
    seed: int = 0,
    muxrate: int | None = None,
) -> SynthInfo:
    """Write a synthetic MPEG-TS video; ``klv(frame_index)`` adds an FFmpeg-muxed KLV stream;
    ``muxrate`` (bit/s) makes a constant-bit-rate stream padded with null packets."""
    import av

    if frames < 1 or width < 16 or height < 16 or fps < 1:
        raise ValidationError(
            "frames >= 1, width/height >= 16, fps >= 1",
            field="synth",
            got=(frames, width, height, fps),
        )
    if codec not in CODECS:
        raise ValidationError("unknown codec", field="codec", expected="|".join(CODECS), got=codec)
    out_path = os.fspath(path)
    rng = np.random.default_rng(seed)
    info = SynthInfo(out_path, frames, width, height, float(fps), codec)
    mux_opts = {"muxrate": str(muxrate)} if muxrate else {}
    with av.open(out_path, "w", format="mpegts", options=mux_opts) as out:
        vs = cast("av.VideoStream", out.add_stream(CODECS[codec], rate=fps))
        vs.width = width
        vs.height = height
        vs.pix_fmt = "yuv420p"
        opts: dict[str, str] = {"g": str(gop)}
        if CODECS[codec] == "libx264":
            opts.update(
                {"preset": "ultrafast", "bf": str(bframes), "x264-params": "log-level=error"}
            )
        elif CODECS[codec] == "libx265":
            opts.update(
                {"preset": "ultrafast", "x265-params": f"log-level=error:bframes={bframes}"}
            )
        else:
            opts.update({"bf": str(bframes)})
        if bitrate:
            vs.bit_rate = bitrate
        vs.options = cast("dict[str, object]", opts)
        ds = out.add_data_stream("klv") if klv is not None else None
        tb = Fraction(1, 90000)
        for i in range(frames):
            img = draw_frame(i, width, height, noise=noise, rng=rng)
            fr = av.VideoFrame.from_ndarray(img, format="bgr24")
            fr.pts = i
            fr.time_base = Fraction(1, fps)
            if ds is not None and klv is not None:
                data = klv(i)
                if data:
                    pkt = av.Packet(data)
                    pkt.stream = ds
                    pkt.pts = pkt.dts = i * 90000 // fps
                    pkt.time_base = tb
                    out.mux(pkt)
                    info.klv_packets += 1
            for p in vs.encode(fr):
                out.mux(p)
        for p in vs.encode():
            out.mux(p)
    from .ts import TsDemuxer

    dem = TsDemuxer(payload_pids=set()).feed_file(out_path)
    info.pts = [f.pts for f in dem.frames if f.pts is not None]
    return info


def synth_flight(
    frames: int,
    fps: float = 30.0,
    *,
    start: datetime | None = None,
    target_lat: float = 50.85,
    target_lon: float = 4.35,
    target_elev: float = 60.0,
    radius_m: float = 2000.0,
    alt_m: float = 1500.0,
    speed_mps: float = 40.0,
    every: int = 3,
) -> list[dict[str, Any]]:
    """Telemetry rows (CSV columns of :mod:`csv_source`) of an aircraft orbiting a target
    counter-clockwise with its sensor on the target (the frame centre wobbles 30 m around it);
    one row every ``every`` frames. The rows are geometrically consistent: the frame centre,
    slant range and target width are what the sensor's relative angles and the platform's
    attitude give on the ellipsoid at ``target_elev``."""
    t0 = (start or datetime(2026, 12, 13, 12, 0, 0, tzinfo=UTC)).timestamp()
    m_per_deg_lat = 111_320.0
    m_per_deg_lon = 111_320.0 * math.cos(math.radians(target_lat))
    rows = []
    omega = speed_mps / radius_m
    for i in range(0, frames + every, every):
        t = i / fps
        ang = omega * t  # position angle from east, counter-clockwise
        e, n = radius_m * math.cos(ang), radius_m * math.sin(ang)
        lat = target_lat + n / m_per_deg_lat
        lon = target_lon + e / m_per_deg_lon
        # velocity direction (counter-clockwise): angle + 90 deg from east -> bearing
        vel_e, vel_n = -math.sin(ang), math.cos(ang)
        heading = math.degrees(math.atan2(vel_e, vel_n)) % 360
        hfov = 20.0 + 5.0 * math.sin(t / 3)
        wob = 30.0 * math.sin(t)  # metres of frame-centre wobble
        lat, lon = round(lat, 7), round(lon, 7)
        heading = round(heading, 3)
        pitch = 1.5
        roll = round(math.degrees(math.atan(speed_mps**2 / (9.81 * radius_m))), 3)
        fc_lat = round(target_lat + wob / m_per_deg_lat, 7)
        fc_lon = round(target_lon + wob / m_per_deg_lon, 7)
        # the sensor points at the frame centre: line of sight on the WGS-84 ellipsoid (heights
        # taken as above the ellipsoid, as the frame geometry does with geoid offset 0), turned
        # into the platform's body frame, so that ST 0601's relative angles (tags 18/19) with
        # the platform's attitude (5-7) give back this frame centre (docs/klv_telemetry.md)
        los = geodetic_to_ecef(fc_lat, fc_lon, target_elev) - geodetic_to_ecef(lat, lon, alt_m)
        slant = float(np.linalg.norm(los))
        body = euler_321(heading, pitch, roll).T @ (ned_to_ecef_matrix(lat, lon).T @ los)
        az = math.degrees(math.atan2(float(body[1]), float(body[0]))) % 360
        el = math.degrees(math.asin(max(-1.0, min(1.0, -float(body[2]) / slant))))
        rows.append(
            {
                "time": datetime.fromtimestamp(t0 + t, UTC)
                .isoformat(timespec="microseconds")
                .replace("+00:00", "Z"),
                "lat": lat,
                "lon": lon,
                "alt": alt_m,
                "heading": heading,
                "pitch": pitch,
                "roll": roll,
                "sensor_az": round(az, 3),
                "sensor_el": round(el, 3),
                "sensor_roll": 0.0,
                "hfov": round(hfov, 3),
                "vfov": round(hfov * 0.75, 3),
                "slant_range": round(slant, 1),
                "target_width": round(2 * slant * math.tan(math.radians(hfov / 2)), 1),
                "frame_lat": fc_lat,
                "frame_lon": fc_lon,
                "frame_elev": target_elev,
                "airspeed": speed_mps,
                "groundspeed": speed_mps,
                "mission": "DEMO01",
                "tail": "GW-4586",
                "platform": "SYNTH-UAV",
                "sensor": "EO",
            }
        )
    return rows


__all__ = ["CODECS", "SynthInfo", "draw_frame", "synth_flight", "synth_video"]
