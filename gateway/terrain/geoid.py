"""Geoid undulation N (height of the EGM96 geoid above the WGS-84 ellipsoid): MSL = HAE - N.

DTED heights are MSL referred to EGM96 (STANAG 3809 / MIL-PRF-89020B); ST 0601 tag 75 and the
frame geometry want heights above the ellipsoid. The model is a grid read with rasterio:

1. the file ``GATEWAY_GEOID_GRID`` names (any GDAL raster of N in metres on EPSG:4326, for
   example PROJ's ``us_nga_egm96_15.tif``);
2. else the EGM96 15' grid of the PROJ data that a registry package installs: Debian's
   ``proj-data`` (``/usr/share/proj/egm96_15.gtx``) or the PROJ data folder of pyproj /
   ``PROJ_DATA`` (``us_nga_egm96_15.tif``, ``egm96_15.gtx``);
3. else :data:`NO_GEOID`: N = 0, flagged ``approximate``; its error is |N| itself, at most
   107 m (EGM96 ranges from -106.99 m south of India to +85.39 m over New Guinea, the extremes
   of the 15' grid).

Bilinear interpolation of the 15' grid adds < 0.1 m next to EGM96's own ~0.5-1 m error.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gateway.errors import ValidationError

#: |N| never exceeds this on EGM96 (the 15' grid's extremes: -106.99 m, +85.39 m)
MAX_UNDULATION_M = 107.0
GRID_NAMES = ("us_nga_egm96_15.tif", "egm96_15.gtx")
SYSTEM_DIRS = ("/usr/share/proj", "/usr/local/share/proj")


@dataclass(slots=True)
class Geoid:
    """N on a regular lat/lon grid (row 0 = north, pixel-is-point posts), bilinear."""

    name: str
    source: str | None = None
    #: bound of the error of N, m (grid: EGM96's own; none: the whole undulation)
    max_error_m: float = 1.0
    approximate: bool = False
    _grid: Any = field(default=None, repr=False)
    _lat0: float = 90.0  # latitude of row 0
    _lon0: float = -180.0  # longitude of column 0
    _step: float = 0.25

    def undulation(self, lat: Any, lon: Any) -> Any:
        """N in metres at (lat, lon) degrees; scalars give a float, arrays an array."""
        if self._grid is None:
            z = np.zeros(np.broadcast(np.asarray(lat), np.asarray(lon)).shape)
            return float(z) if z.ndim == 0 else z
        if isinstance(lat, (float, int)) and isinstance(lon, (float, int)):
            return self._point(float(lat), float(lon))
        g = self._grid
        # np.minimum(np.maximum()) is np.clip without its Python-level checks (a third of
        # the time of one point: TAK asks two points per update)
        mn, mx = np.minimum, np.maximum
        la = mn(mx(np.asarray(lat, dtype=float), -90.0), 90.0)
        lo = np.asarray(lon, dtype=float)
        r = (self._lat0 - la) / self._step
        c = ((lo - self._lon0) % 360.0) / self._step
        rows, cols = g.shape
        r0 = mn(mx(np.floor(r).astype(np.int64), 0), rows - 2)
        c0 = np.floor(c).astype(np.int64) % cols
        c1 = (c0 + 1) % cols
        fr = mn(mx(r - r0, 0.0), 1.0)
        fc = c - np.floor(c)
        v = (g[r0, c0] * (1 - fc) + g[r0, c1] * fc) * (1 - fr) + (
            g[r0 + 1, c0] * (1 - fc) + g[r0 + 1, c1] * fc
        ) * fr
        return float(v) if np.ndim(v) == 0 else v

    def _point(self, lat: float, lon: float) -> float:
        """:meth:`undulation` of one point in plain floats: the same operations in the same
        order as the array form (IEEE doubles both: the same bits), without numpy's per-call
        cost on 0-d arrays (about 1 us here against 12 us; TAK asks two points per update)."""
        la = min(max(lat, -90.0), 90.0)
        step = self._step
        r = (self._lat0 - la) / step
        c = ((lon - self._lon0) % 360.0) / step
        if not (math.isfinite(r) and math.isfinite(c)):
            return math.nan  # NaN in: NaN out, as the array form gives
        g = self._grid
        rows, cols = g.shape
        r0 = min(max(math.floor(r), 0), rows - 2)
        fl = math.floor(c)
        c0 = fl % cols
        c1 = (c0 + 1) % cols
        fr = min(max(r - r0, 0.0), 1.0)
        fc = c - fl
        at = g.item
        return (at(r0, c0) * (1 - fc) + at(r0, c1) * fc) * (1 - fr) + (
            at(r0 + 1, c0) * (1 - fc) + at(r0 + 1, c1) * fc
        ) * fr

    def msl_to_hae(self, h_msl: Any, lat: Any, lon: Any) -> Any:
        return h_msl + self.undulation(lat, lon)

    def hae_to_msl(self, h_hae: Any, lat: Any, lon: Any) -> Any:
        return h_hae - self.undulation(lat, lon)

    def describe(self) -> dict[str, Any]:
        return {
            "geoid": self.name,
            "source": self.source,
            "approximate": self.approximate,
            "max_error_m": self.max_error_m,
        }


#: no grid found: N = 0 (documented approximation, error up to 107 m)
NO_GEOID = Geoid(
    name="none (N = 0: MSL taken as the ellipsoid)",
    max_error_m=MAX_UNDULATION_M,
    approximate=True,
)


def load_geoid_grid(path: str | os.PathLike[str]) -> Geoid:
    """A geoid grid file (GDAL raster on EPSG:4326, N in metres, global, pixel-is-point or
    -area; GTX and GeoTIFF both read)."""
    import rasterio

    src = os.fspath(path)
    try:
        with rasterio.open(src) as ds:
            grid = ds.read(1).astype(np.float64)
            t = ds.transform
    except Exception as exc:  # rasterio raises its own RasterioIOError
        raise ValidationError(
            "cannot read the geoid grid", source=src, rule="a GDAL raster of N", got=str(exc)
        ) from None
    step = float(t.a)
    if step <= 0 or abs(float(t.e) + step) > 1e-9:
        raise ValidationError(
            "geoid grid is not a north-up square lat/lon grid", source=src, got=str(t)
        )
    # posts at pixel centres
    return Geoid(
        name=f"EGM96 grid {Path(src).name}",
        source=src,
        max_error_m=1.0,
        _grid=grid,
        _lat0=float(t.f) - step / 2,
        _lon0=float(t.c) + step / 2,
        _step=step,
    )


def _candidates() -> list[Path]:
    dirs: list[Path] = []
    for env in ("PROJ_DATA", "PROJ_LIB"):
        if os.environ.get(env):
            dirs += [Path(p) for p in os.environ[env].split(os.pathsep) if p]
    try:
        import pyproj

        dirs.append(Path(pyproj.datadir.get_data_dir()))
        dirs.append(Path(pyproj.datadir.get_user_data_dir()))
    except Exception:  # pragma: no cover - pyproj is a dependency
        pass
    dirs += [Path(d) for d in SYSTEM_DIRS]
    return [d / n for d in dirs for n in GRID_NAMES]


_CACHE: dict[str, Geoid] = {}


def default_geoid() -> Geoid:
    """The geoid model of this installation (see the module doc), loaded once."""
    key = os.environ.get("GATEWAY_GEOID_GRID", "")
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    if key:
        g = load_geoid_grid(key)
    else:
        g = NO_GEOID
        for p in _candidates():
            if p.is_file():
                g = load_geoid_grid(p)
                break
    _CACHE[key] = g
    return g


__all__ = ["MAX_UNDULATION_M", "NO_GEOID", "Geoid", "default_geoid", "load_geoid_grid"]
