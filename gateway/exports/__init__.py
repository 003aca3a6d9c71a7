"""Exports people look at: GeoJSON, KML for Google Earth and a PNG map of a plan over the
airspaces, conflicts highlighted. Each takes the model's MissionPlan, Airspaces and Conflicts
(the official CRD export is the stored text of an approved version, see ``gateway.app.plans``).

The exporters are loaded on first use, so that importing one does not pull in matplotlib.
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "dump_geojson": "geojson",
    "to_geojson": "geojson",
    "dump_kml": "kml",
    "build_kml": "kml",
    "render_png": "png",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
