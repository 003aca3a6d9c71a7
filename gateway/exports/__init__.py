"""Exports people look at: GeoJSON, KML for Google Earth and a PNG map of a plan over the
airspaces, conflicts highlighted. Each takes the model's MissionPlan, Airspaces and Conflicts
(the official CRD export is ``gateway.crd.dump_string`` of an approved version, assembled in
``gateway.app.plans``)."""

from __future__ import annotations

from .geojson import dump_geojson, to_geojson
from .kml import dump_kml
from .png import render_png

__all__ = ["dump_geojson", "dump_kml", "render_png", "to_geojson"]
