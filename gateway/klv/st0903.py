"""MISB ST 0903 VMTI Local Set (ST 0601 tag 74): carried byte-exact, header items decoded.

The set is kept as its bytes (:attr:`VmtiLocalSet.raw`, re-encoded unchanged); the header items
are decoded for display: 2 Precision Time Stamp (µs), 3 VMTI System Name, 4 VMTI LS Version,
5 Total Number of Targets Detected, 6 Number of Reported Targets, 7 Motion Imagery Frame
Number, 8 Frame Width, 9 Frame Height, 10 VMTI Source Sensor, 11/12 horizontal / vertical field
of view (IMAPB 0..180 degrees). Target, algorithm and ontology series (101, 102, 103) and any
other item stay raw in :attr:`VmtiLocalSet.items`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from gateway.errors import DecodeError

from ._ber import VMTI_LS_KEY, decode_ber_length, decode_ber_oid
from .st1201 import imapb

_NAMES = {
    1: "checksum",
    2: "timestamp",
    3: "system_name",
    4: "version",
    5: "targets_detected",
    6: "targets_reported",
    7: "frame_number",
    8: "frame_width",
    9: "frame_height",
    10: "source_sensor",
    11: "horizontal_fov",
    12: "vertical_fov",
    13: "miis_id",
    101: "vtarget_series",
    102: "algorithm_series",
    103: "ontology_series",
}


@dataclass(slots=True)
class VmtiLocalSet:
    """A VMTI local set: ``raw`` (the exact bytes), ``items`` (tag -> value bytes, first
    occurrence), and the decoded header fields."""

    raw: bytes
    items: dict[int, bytes] = field(default_factory=dict)
    timestamp: int | None = None
    system_name: str | None = None
    version: int | None = None
    targets_detected: int | None = None
    targets_reported: int | None = None
    frame_number: int | None = None
    frame_width: int | None = None
    frame_height: int | None = None
    source_sensor: str | None = None
    horizontal_fov: float | None = None
    vertical_fov: float | None = None

    def to_bytes(self) -> bytes:
        return self.raw

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"size": len(self.raw)}
        for name in (
            "timestamp",
            "system_name",
            "version",
            "targets_detected",
            "targets_reported",
            "frame_number",
            "frame_width",
            "frame_height",
            "source_sensor",
            "horizontal_fov",
            "vertical_fov",
        ):
            v = getattr(self, name)
            if v is not None:
                out[name] = v
        out["tags"] = sorted(self.items)
        return out


def _text(b: bytes) -> str:
    return b.decode("utf-8", errors="replace")


def decode_vmti(data: bytes | bytearray | memoryview, *, base_offset: int = 0) -> VmtiLocalSet:
    """Decode a bare VMTI local set (the value of ST 0601 tag 74), or a standalone one starting
    with the ST 0903 key."""
    b = bytes(data)
    pos, end = 0, len(b)
    if b[:16] == VMTI_LS_KEY:
        n, pos = decode_ber_length(b, 16, end)
        if pos + n > end:
            raise DecodeError(
                "truncated VMTI set", offset=base_offset, set_id="ST 0903", rule="ST 0903"
            )
        end = pos + n
        b = b[:end]  # one standalone set (files may hold several)
    out = VmtiLocalSet(raw=b)
    while pos < end:
        t, j = decode_ber_oid(b, pos, end)
        n, j = decode_ber_length(b, j, end)
        if j + n > end:
            raise DecodeError(
                "item runs past the end of the VMTI set",
                offset=base_offset + pos,
                set_id="ST 0903",
                field=t,
                rule="ST 0903",
            )
        v = b[j : j + n]
        out.items.setdefault(t, v)
        name = _NAMES.get(t)
        if t in (2, 4, 5, 6, 7, 8, 9) and 1 <= n <= 8:
            setattr(out, name, int.from_bytes(v, "big"))  # type: ignore[arg-type]
        elif t in (3, 10):
            setattr(out, name, _text(v))  # type: ignore[arg-type]
        elif t in (11, 12) and 1 <= n <= 8:
            fv = imapb(0.0, 180.0, n).decode_int(int.from_bytes(v, "big"), v)
            if isinstance(fv, float) and math.isfinite(fv):
                setattr(out, name, fv)  # type: ignore[arg-type]
        pos = j + n
    return out


__all__ = ["VmtiLocalSet", "decode_vmti"]
