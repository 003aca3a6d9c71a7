"""Where the sensor looks: frame centre, corners, slant range and target width (ST 0601 tags
21-33, 57, 82-89) from the platform's position and attitude and the sensor's pointing.

Seed Table B2-5.1 (L21701-21713) leaves these elements to the UCS ("-" in the DLI column, or
DLI 0302.16-.18 only when the VSM reports an image position, seed L11204). The model:

* **Earth**: with a terrain source (``terrain``, :class:`gateway.terrain.TerrainSource`) each
  ray is marched along the tiles' surface (heights above the ellipsoid = DTED MSL + geoid N):
  sampled every half post from where it crosses the highest post down to where it crosses the
  lowest, the first sample below the ground brackets the hit, refined by regula falsi on the
  bilinear surface. A ray that leaves the tiles (or crosses a void) before meeting the ground
  falls back to the ellipsoid raised by ``terrain_m`` and is flagged (``on_terrain`` False).
  Without terrain: the WGS-84 ellipsoid raised by a constant terrain height ``terrain_m``
  (metres above the ellipsoid; default 0): the surface is the ellipsoid with semi-axes
  ``a + h``, ``b + h``, which is within millimetres of "constant ellipsoidal height h" for any
  terrain height below 10 km. No refraction.
* **Heights**: ST 0601 tags 15 and 25 are MSL; the ellipsoid height is MSL plus
  ``geoid_offset_m`` (the geoid undulation N at the sensor, from
  :mod:`gateway.terrain.geoid` in the DLI mapping).
* **Frames**: NED at the platform; platform body x forward, y right, z down, rotated by
  heading (psi), pitch (theta), roll (phi) in the aerospace 3-2-1 order (DLI #4000 Psi, Theta,
  Phi, seed L7777-7781, and ST 0601 tags 5-7). The sensor frame is the body frame rotated by
  the relative azimuth (clockwise from the nose, DLI 0302.12 "+ right of aircraft x axis",
  seed L11196), elevation (up positive, 0302.10, seed L11189) and roll (clockwise, 0302.14,
  seed L11201) in the same 3-2-1 order: these are ST 0601 tags 18, 19, 20.
* **Image**: the boresight is the frame centre; corner k is the ray through
  (+/- tan(HFOV/2), +/- tan(VFOV/2)) on the unit image plane, in the ST 0601 order 1 upper
  left, 2 upper right, 3 lower right, 4 lower left (image "up" = sensor -z).

A ray that does not meet the surface (above the horizon) gives None for its point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: WGS-84 (NIMA TR8350.2)
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_B = WGS84_A * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


def geodetic_to_ecef(lat_deg: float, lon_deg: float, h: float) -> np.ndarray:
    """ECEF (m) of a geodetic point on WGS-84."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s * s)
    return np.array(
        [(n + h) * c * math.cos(lon), (n + h) * c * math.sin(lon), (n * (1.0 - WGS84_E2) + h) * s]
    )


def ecef_to_geodetic(p: np.ndarray) -> tuple[float, float, float]:
    """(lat deg, lon deg, ellipsoidal height m) of an ECEF point (Bowring, then 3 Newton-style
    refinements: sub-millimetre everywhere outside the Earth's core)."""
    x, y, z = float(p[0]), float(p[1]), float(p[2])
    lon = math.atan2(y, x)
    r = math.hypot(x, y)
    if r < 1e-9:
        return (90.0 if z >= 0 else -90.0), math.degrees(lon), abs(z) - WGS84_B
    ep2 = WGS84_E2 / (1.0 - WGS84_E2)
    beta = math.atan2(z * WGS84_A, r * WGS84_B)
    lat = math.atan2(
        z + ep2 * WGS84_B * math.sin(beta) ** 3, r - WGS84_E2 * WGS84_A * math.cos(beta) ** 3
    )
    for _ in range(3):
        beta = math.atan2((1.0 - WGS84_F) * math.sin(lat), math.cos(lat))
        lat = math.atan2(
            z + ep2 * WGS84_B * math.sin(beta) ** 3, r - WGS84_E2 * WGS84_A * math.cos(beta) ** 3
        )
    s = math.sin(lat)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s * s)
    h = r * math.cos(lat) + (z + WGS84_E2 * n * s) * s - n
    return math.degrees(lat), math.degrees(lon), h


def ned_to_ecef_matrix(lat_deg: float, lon_deg: float) -> np.ndarray:
    """Columns: the north, east and down unit vectors at (lat, lon), in ECEF."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sl, cl = math.sin(lat), math.cos(lat)
    so, co = math.sin(lon), math.cos(lon)
    return np.array(
        [
            [-sl * co, -so, -cl * co],
            [-sl * so, co, -cl * so],
            [cl, 0.0, -sl],
        ]
    )


def euler_321(yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """Rotation from a child frame to its parent: Rz(yaw) Ry(pitch) Rx(roll) (x forward,
    y right, z down; yaw clockwise seen from above, pitch nose up, roll right side down)."""
    y, p, r = math.radians(yaw_deg), math.radians(pitch_deg), math.radians(roll_deg)
    cy, sy = math.cos(y), math.sin(y)
    cp, sp = math.cos(p), math.sin(p)
    cr, sr = math.cos(r), math.sin(r)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def ray_ellipsoid(origin: np.ndarray, direction: np.ndarray, height: float = 0.0) -> float | None:
    """Distance along the unit ``direction`` from ``origin`` (ECEF) to the first crossing of the
    ellipsoid raised by ``height``; None when the ray misses it (or the origin is inside it and
    the crossing lies behind)."""
    a = WGS84_A + height
    b = WGS84_B + height
    ox, oy, oz = origin[0] / a, origin[1] / a, origin[2] / b
    dx, dy, dz = direction[0] / a, direction[1] / a, direction[2] / b
    qa = dx * dx + dy * dy + dz * dz
    qb = 2.0 * (ox * dx + oy * dy + oz * dz)
    qc = ox * ox + oy * oy + oz * oz - 1.0
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0 or qa == 0.0:
        return None
    sq = math.sqrt(disc)
    s1 = (-qb - sq) / (2.0 * qa)
    s2 = (-qb + sq) / (2.0 * qa)
    if qc < 0.0:  # below the surface: the sensor is underground
        return None
    if qc == 0.0:
        return 0.0
    del s2
    if s1 > 0.0:
        return float(s1)
    return None


@dataclass(slots=True)
class GroundPoint:
    lat: float
    lon: float
    height: float  #: ellipsoidal height, m
    range_m: float  #: distance from the sensor, m
    on_terrain: bool = False  #: True: on the terrain tiles; False: on the (raised) ellipsoid


@dataclass(slots=True)
class FrameGeometry:
    """Where the frame lies on the ground (None members: the ray misses the surface)."""

    centre: GroundPoint | None
    corners: list[GroundPoint | None]  #: upper left, upper right, lower right, lower left
    target_width_m: float | None  #: 2 * slant range * tan(HFOV / 2)
    ground_range_m: float | None  #: sensor nadir to frame centre, along the ellipsoid
    #: "terrain" (every point on the tiles), "ellipsoid" (none) or "mixed"
    surface: str = "ellipsoid"


def _ground_range(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Geodesic distance on WGS-84 (pyproj's Geod, Karney's algorithm)."""
    from pyproj import Geod

    g = _GEOD_CACHE.get("g")
    if g is None:
        g = _GEOD_CACHE["g"] = Geod(ellps="WGS84")
    _a, _b, d = g.inv(lon1, lat1, lon2, lat2)
    return float(d)


_GEOD_CACHE: dict[str, Any] = {}


def sensor_rotation(
    heading: float, pitch: float, roll: float, az: float, el: float, sensor_roll: float
) -> np.ndarray:
    """Sensor frame -> NED: platform attitude then the sensor's relative angles (degrees)."""
    return euler_321(heading, pitch, roll) @ euler_321(az, el, sensor_roll)


def _mat_321(yaw: float, pitch: float, roll: float) -> tuple[tuple[float, ...], ...]:
    """:func:`euler_321` in plain floats (degrees in), rows of the 3x3 matrix."""
    y, p, r = math.radians(yaw), math.radians(pitch), math.radians(roll)
    cy, sy = math.cos(y), math.sin(y)
    cp, sp = math.cos(p), math.sin(p)
    cr, sr = math.cos(r), math.sin(r)
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def _mul(
    a: tuple[tuple[float, ...], ...], b: tuple[tuple[float, ...], ...]
) -> tuple[tuple[float, ...], ...]:
    # written out (row i, column j: a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j]):
    # a third of the time of nested generators, the same sums in the same order
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = b
    return (
        (a00 * b00 + a01 * b10 + a02 * b20, a00 * b01 + a01 * b11 + a02 * b21,
         a00 * b02 + a01 * b12 + a02 * b22),
        (a10 * b00 + a11 * b10 + a12 * b20, a10 * b01 + a11 * b11 + a12 * b21,
         a10 * b02 + a11 * b12 + a12 * b22),
        (a20 * b00 + a21 * b10 + a22 * b20, a20 * b01 + a21 * b11 + a22 * b21,
         a20 * b02 + a21 * b12 + a22 * b22),
    )  # fmt: skip


#: the constant factors of :func:`_geodetic`'s iteration, multiplied once
_EP2_B = WGS84_E2 / (1.0 - WGS84_E2) * WGS84_B
_E2_A = WGS84_E2 * WGS84_A
_ONE_F = 1.0 - WGS84_F


def _geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    sin, cos, atan2 = math.sin, math.cos, math.atan2
    lon = atan2(y, x)
    r = math.hypot(x, y)
    if r < 1e-9:
        return (90.0 if z >= 0 else -90.0), math.degrees(lon), abs(z) - WGS84_B
    beta = atan2(z * WGS84_A, r * WGS84_B)
    lat = 0.0
    for _ in range(4):
        lat = atan2(z + _EP2_B * sin(beta) ** 3, r - _E2_A * cos(beta) ** 3)
        beta = atan2(_ONE_F * sin(lat), cos(lat))
    sl = math.sin(lat)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * sl * sl)
    h = r * math.cos(lat) + (z + WGS84_E2 * n * sl) * sl - n
    return math.degrees(lat), math.degrees(lon), h


def _hits(
    origin: tuple[float, float, float],
    r: tuple[tuple[float, ...], ...],
    rays: list[tuple[float, float]],
    height: float,
) -> list[GroundPoint | None]:
    """Sensor-frame rays (1, y, z) rotated by ``r`` into ECEF and intersected with the raised
    ellipsoid (plain floats: a 3x3 problem is faster without numpy)."""
    ia = 1.0 / (WGS84_A + height)
    ib = 1.0 / (WGS84_B + height)
    ox, oy, oz = origin
    sx, sy, sz = ox * ia, oy * ia, oz * ib
    qc = sx * sx + sy * sy + sz * sz - 1.0
    out: list[GroundPoint | None] = [None] * len(rays)
    if qc < 0.0:
        return out
    for k, (vy, vz) in enumerate(rays):
        norm = math.sqrt(1.0 + vy * vy + vz * vz)
        v0, v1, v2 = 1.0 / norm, vy / norm, vz / norm
        dx = r[0][0] * v0 + r[0][1] * v1 + r[0][2] * v2
        dy = r[1][0] * v0 + r[1][1] * v1 + r[1][2] * v2
        dz = r[2][0] * v0 + r[2][1] * v1 + r[2][2] * v2
        ex, ey, ez = dx * ia, dy * ia, dz * ib
        qa = ex * ex + ey * ey + ez * ez
        qb = 2.0 * (sx * ex + sy * ey + sz * ez)
        disc = qb * qb - 4.0 * qa * qc
        if disc < 0.0 or qa == 0.0:
            continue
        t = (-qb - math.sqrt(disc)) / (2.0 * qa)
        if t <= 0.0:
            continue
        lat, lon, h = _geodetic(ox + t * dx, oy + t * dy, oz + t * dz)
        out[k] = GroundPoint(lat, lon, h, t)
    return out


def _geodetic_np(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, ...]:
    """Vectorised ECEF -> (lat deg, lon deg, h m), Bowring with two refinements (mm-level
    below 10 km)."""
    lon = np.arctan2(y, x)
    r = np.hypot(x, y)
    ep2 = WGS84_E2 / (1.0 - WGS84_E2)
    beta = np.arctan2(z * WGS84_A, r * WGS84_B)
    lat = beta
    for _ in range(2):
        lat = np.arctan2(
            z + ep2 * WGS84_B * np.sin(beta) ** 3, r - WGS84_E2 * WGS84_A * np.cos(beta) ** 3
        )
        beta = np.arctan2((1.0 - WGS84_F) * np.sin(lat), np.cos(lat))
    sl = np.sin(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    h = r * np.cos(lat) + (z + WGS84_E2 * n * sl) * sl - n
    return np.degrees(lat), np.degrees(lon), h


def _ellipsoid_t(o: np.ndarray, d: np.ndarray, height: float) -> np.ndarray:
    """Per ray (rows of ``d``): distance to the ellipsoid raised by ``height`` (NaN: misses;
    0 when the origin is already below it)."""
    a, b = WGS84_A + height, WGS84_B + height
    sc = np.array([1 / a, 1 / a, 1 / b])
    so = o * sc
    e = d * sc
    qa = (e * e).sum(axis=1)
    qb = 2.0 * (e @ so)
    qc = float(so @ so) - 1.0
    if qc <= 0.0:
        return np.zeros(len(d))
    disc = qb * qb - 4.0 * qa * qc
    t = np.full(len(d), np.nan)
    ok = disc >= 0.0
    t[ok] = (-qb[ok] - np.sqrt(disc[ok])) / (2.0 * qa[ok])
    t[t <= 0.0] = np.nan
    return t


#: a ray is marched at most this many samples (beyond: the step grows)
MAX_MARCH_SAMPLES = 4096


def march_terrain(
    terrain: Any, origin: np.ndarray, dirs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each unit ECEF ray (rows of ``dirs``) from ``origin`` to the terrain
    surface (HAE), and a mask of the rays that met it (False: left the tiles, crossed a void
    or passed above every post)."""
    hr = getattr(terrain, "_hae_range", None)
    if hr is None:
        hr = terrain._hae_range = terrain.height_range_hae()
    hmin, hmax = hr
    k = len(dirs)
    t0 = np.nan_to_num(_ellipsoid_t(origin, dirs, hmax), nan=0.0)
    t1 = _ellipsoid_t(origin, dirs, hmin)
    hit_t = np.full(k, np.nan)
    ok = np.isfinite(t1) & (t1 >= t0)
    if not ok.any():
        return hit_t, np.zeros(k, dtype=bool)
    step = max(float(terrain.finest_spacing_m) / 2.0, 1.0)
    span = float(np.max(np.where(ok, t1 - t0, 0.0)))
    n = min(max(int(span / step) + 2, 2), MAX_MARCH_SAMPLES)
    frac = np.linspace(0.0, 1.0, n)
    ts = t0[:, None] + (np.where(ok, t1, t0) - t0)[:, None] * frac[None, :]  # k x n
    # the march samples in a local frame at the sensor's nadir: east, north, up are linear in
    # t along a ray, the ellipsoid is its osculating paraboloid (h ~ u + e^2/2N + n^2/2M) and
    # lat/lon linear in n/e: within ~1 m over a frame's few km, enough to bracket the crossing,
    # which the refinement below then solves with the exact geodetic conversion
    lat0, lon0, h0 = _geodetic(float(origin[0]), float(origin[1]), float(origin[2]))
    sl, cl = math.sin(math.radians(lat0)), math.cos(math.radians(lat0))
    so, co = math.sin(math.radians(lon0)), math.cos(math.radians(lon0))
    w = math.sqrt(1.0 - WGS84_E2 * sl * sl)
    rn = WGS84_A / w
    rm = WGS84_A * (1.0 - WGS84_E2) / w**3
    enu = np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])
    de = dirs @ enu.T  # k x 3: d(east, north, up)/dt
    inv_rn, inv_rm, inv_rncl = 0.5 / rn, 0.5 / rm, 1.0 / (rn * cl)
    k_deg = 180.0 / math.pi

    def local(tt: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ee = d[:, 0:1] * tt if tt.ndim == 2 else d[:, 0] * tt
        no = d[:, 1:2] * tt if tt.ndim == 2 else d[:, 1] * tt
        up = d[:, 2:3] * tt if tt.ndim == 2 else d[:, 2] * tt
        hh = h0 + up + ee * ee * inv_rn + no * no * inv_rm
        return lat0 + k_deg * (no / rm), lon0 + k_deg * (ee * inv_rncl), hh

    la, lo, h = local(ts, de)
    # N over one frame's footprint: one value, at the sensor's nadir (EGM96 changes by well
    # under 1 m over the few km a frame spans), cached per 0.01 deg
    key = (round(lat0, 2), round(lon0, 2))
    cache = terrain.__dict__.setdefault("_n_cache", {})
    nn = cache.get(key)
    if nn is None:
        if len(cache) > 4096:
            cache.clear()
        nn = cache[key] = float(terrain.geoid.undulation(lat0, lon0))
    diff = h - (terrain.elevation(la, lo) + nn)
    below = diff <= 0.0
    bad = np.isnan(diff)
    first_below = np.where(below.any(axis=1), below.argmax(axis=1), n)
    first_bad = np.where(bad.any(axis=1), bad.argmax(axis=1), n)
    met = ok & (first_below < n) & (first_below <= first_bad)
    rows = np.flatnonzero(met)
    if rows.size:
        j = first_below[rows]
        jp = np.maximum(j - 1, 0)
        ta, tb = ts[rows, jp], ts[rows, j]
        fa, fb = diff[rows, jp], diff[rows, j]
        d = de[rows]
        for _ in range(3):  # regula falsi on a half-post bracket
            den = fa - fb
            same = den == 0.0
            tm = np.where(same, tb, ta + (tb - ta) * fa / np.where(same, 1.0, den))
            q = local(tm, d)
            fm = q[2] - (terrain.elevation(q[0], q[1]) + nn)
            fm[np.isnan(fm)] = 0.0
            up = fm > 0.0
            ta, fa = np.where(up, tm, ta), np.where(up, fm, fa)
            tb, fb = np.where(up, tb, tm), np.where(up, fb, fm)
        hit_t[rows] = np.where(np.abs(fa) < np.abs(fb), ta, tb)
    return hit_t, met


def _terrain_hits(
    terrain: Any,
    origin: tuple[float, float, float],
    r: tuple[tuple[float, ...], ...],
    rays: list[tuple[float, float]],
    fallback_height: float,
) -> list[GroundPoint | None]:
    o = np.array(origin)
    v = np.array([(1.0, vy, vz) for vy, vz in rays])
    v /= np.linalg.norm(v, axis=1)[:, None]
    dirs = v @ np.array(r).T
    t, met = march_terrain(terrain, o, dirs)
    fb = _hits(origin, r, rays, fallback_height) if not met.all() else [None] * len(rays)
    out: list[GroundPoint | None] = []
    for k in range(len(rays)):
        if met[k]:
            p = o + t[k] * dirs[k]
            lat, lon, h = _geodetic(float(p[0]), float(p[1]), float(p[2]))
            out.append(GroundPoint(lat, lon, h, float(t[k]), True))
        else:
            out.append(fb[k])
    return out


def frame_geometry(
    lat: float,
    lon: float,
    alt_msl: float,
    heading: float,
    pitch: float,
    roll: float,
    az: float,
    el: float,
    sensor_roll: float = 0.0,
    hfov: float | None = None,
    vfov: float | None = None,
    *,
    terrain_m: float = 0.0,
    geoid_offset_m: float = 0.0,
    terrain: Any = None,
    ground_range: bool = True,
) -> FrameGeometry:
    """Intersect the boresight (and the corner rays when both FOVs are given) with the
    surface (``terrain``'s tiles, else the ellipsoid raised by ``terrain_m``). Angles in
    degrees (ST 0601 conventions), heights in metres. ``ground_range`` False: no geodesic to
    the frame centre (``ground_range_m`` None), for a caller that does not use it."""
    h = alt_msl + geoid_offset_m
    la, lo = math.radians(lat), math.radians(lon)
    sla, cla, slo, clo = math.sin(la), math.cos(la), math.sin(lo), math.cos(lo)
    nn = WGS84_A / math.sqrt(1.0 - WGS84_E2 * sla * sla)
    origin = ((nn + h) * cla * clo, (nn + h) * cla * slo, (nn * (1.0 - WGS84_E2) + h) * sla)
    ned = (
        (-sla * clo, -slo, -cla * clo),
        (-sla * slo, clo, -cla * slo),
        (cla, 0.0, -sla),
    )
    r = _mul(ned, _mul(_mat_321(heading, pitch, roll), _mat_321(az, el, sensor_roll)))
    rays = [(0.0, 0.0)]
    with_corners = (
        hfov is not None and vfov is not None and 0.0 < hfov < 180.0 and 0.0 < vfov < 180.0
    )
    if with_corners:
        assert hfov is not None and vfov is not None
        th, tv = math.tan(math.radians(hfov) / 2), math.tan(math.radians(vfov) / 2)
        rays += [(-th, -tv), (th, -tv), (th, tv), (-th, tv)]
    if terrain is not None:
        pts = _terrain_hits(terrain, origin, r, rays, terrain_m)
    else:
        pts = _hits(origin, r, rays, terrain_m)
    centre = pts[0]
    corners: list[GroundPoint | None] = pts[1:] if with_corners else [None] * 4
    width = None
    ground = None
    if centre is not None:
        if hfov is not None and 0.0 < hfov < 180.0:
            width = 2.0 * centre.range_m * math.tan(math.radians(hfov) / 2)
        if ground_range:
            ground = _ground_range(lat, lon, centre.lat, centre.lon)
    flags = [p.on_terrain for p in pts if p is not None]
    surface = "terrain" if flags and all(flags) else ("mixed" if any(flags) else "ellipsoid")
    return FrameGeometry(centre, corners, width, ground, surface)


__all__ = [
    "WGS84_A",
    "WGS84_B",
    "WGS84_E2",
    "WGS84_F",
    "FrameGeometry",
    "GroundPoint",
    "ecef_to_geodetic",
    "euler_321",
    "frame_geometry",
    "geodetic_to_ecef",
    "march_terrain",
    "ned_to_ecef_matrix",
    "ray_ellipsoid",
    "sensor_rotation",
]
