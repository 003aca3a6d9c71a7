"""Seed Table B2-5.1 as data: which DLI telemetry field each EG0601 KLV element comes from,
how it is converted, and a packet builder that applies it at each video frame's time.

Attachment B2-5 (seed L21661-21765) lists the EG 0601.1 elements a STANAG 4586 UCS provides
and "which unique DLI message/field is to be used" (seed L21670-21672); Appendix 2 §3.9.2.2
(seed L17706-17715) requires the KLV at the CCI in STANAG 4609 streams. :data:`ROWS` holds the
table's 72 rows, each with the DLI fields actually read (after the errata below), the
conversion, and the seed line. The DLI prefixes are legacy (Ed 2) numbers: 0101 = #4000
Inertial States, 0102 = #3009 Air and Ground Relative States, 0104 = #3002 Vehicle Operating
States, 0020 = #3 Vehicle ID, 0302 = #21101 EO/IR/Laser Operating State.

Errata and gaps of the table (each documented in docs/klv_telemetry.md and
docs/decisions.md; :data:`ERRATA`):

* tag 59 Platform Call Sign prints 0020.08 (seed L21739), which is #3 Owning Country Code
  (seed L5984): the call sign is 0020.11 ATC Call Sign (seed L5998);
* tag 34 Icing Detected is "D&C" with an empty DLI cell (seed L21714): no DLI field; omitted;
* tag 11 Image Source Sensor is "D&C" with "-" (seed L21691): taken from 0302.09 Image
  Output State (seed L11182), the DLI field saying which sensor makes the image, else from
  0302.05 Addressed Sensor (seed L11167);
* tag 21 Slant Range prints "-" (seed L21701) although 0302.21 Reported Range (seed L11230)
  is a measured range to the reported image location: used when valid (> 0), else computed;
* tag 58 Platform Fuel Remaining <- 0104.16 (seed L21738) is a percentage of usable energy
  (seed L6932), KLV wants kilograms: written only with a configured capacity;
* tag 37 Static Pressure <- 0102.14 Pressure Altitude, tag 49 Differential Pressure <-
  0102.07 Indicated Airspeed, tag 38 Density Altitude <- 0102.08 & 0102.14: not copies but
  ISA derivations (documented formulas);
* tag 15 Sensor True Altitude (MSL) <- 0101.06, whose reference is 0101.07 Altitude Type
  (seed L7753): converted per type;
* tag 66 prints "Target Location Covariance Matrix" without an interface (seed L21746-21748):
  deprecated in ST 0601, never written.

Elements the table leaves to the UCS ("-") that are computed here: 12 (the image
coordinate system), 21, 22, 23-25 when the VSM reports no image position (0302.15 = 0), 26-33
or 82-89 (corners), 57 (ground range); 48 (security, from the plan/mission classification)
and 65 (version) come from the encoder. Beyond the EG 0601.1 table: 75 (sensor ellipsoid
height), 79/80 (sensor north/east velocity, 0101.08/.09), 90/91 (full-range pitch/roll when
tags 6/7 overflow).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from gateway.errors import ValidationError
from gateway.model import UNCLASSIFIED

from .frame_geometry import frame_geometry
from .st0102 import encode_security
from .st0601 import ERROR, TAGS, Raw, encode_packet
from .telemetry import TelemetrySeries, TelemetryState
from .ts import PTS_CLOCK, pts_diff

# DLI message numbers (Ed 3)
INERTIAL = 4000  # 0101
AIR_GROUND = 3009  # 0102
OPERATING = 3002  # 0104
VEHICLE_ID = 3  # 0020
EO_IR = 21101  # 0302
VEHICLE_CONFIG = 3000  # 0100

PREFIX_TO_MESSAGE = {
    "0101": INERTIAL,
    "0102": AIR_GROUND,
    "0104": OPERATING,
    "0020": VEHICLE_ID,
    "0302": EO_IR,
    "0100": VEHICLE_CONFIG,
}


class MappingRow(NamedTuple):
    """One row of seed Table B2-5.1 and what this module does with it."""

    tag: int
    name: str  #: EG 0601.1 element name as printed
    suggested: bool  #: the "X" column
    interface: str  #: "D&C", "Co" or "" (as printed)
    printed: str  #: the DLI unique identifier(s) as printed, "" for "-"
    fields: tuple[tuple[int, str], ...]  #: (DLI message, field key) actually read
    source: str  #: "dli", "computed", "encoder", "config" or "none"
    conversion: str
    line: int  #: seed line of the row
    erratum: str = ""


def _r(
    tag: int,
    name: str,
    x: bool,
    iface: str,
    printed: str,
    fields: tuple[tuple[int, str], ...],
    source: str,
    conversion: str,
    line: int,
    erratum: str = "",
) -> MappingRow:
    return MappingRow(tag, name, x, iface, printed, fields, source, conversion, line, erratum)


I, A, O, V, E = INERTIAL, AIR_GROUND, OPERATING, VEHICLE_ID, EO_IR  # noqa: E741

# fmt: off
#: seed Table B2-5.1 (L21681-21754), one row per EG 0601.1 tag 1-72
ROWS: tuple[MappingRow, ...] = (
    _r(1, "Checksum", True, "Co", "", (), "encoder", "ST 0601 running 16-bit sum, computed by the encoder", 21681),
    _r(2, "UNIX Time Stamp", True, "D&C", "0101.01", ((I, "time_stamp"),), "dli", "frame time (interpolated telemetry time) -> us since 1970: (DLI ms since 2000 + 946684800000) * 1000, the 2^40 ms roll-over (2034-11-03) unwrapped against the recording / receipt time", 21682),
    _r(3, "Mission ID", True, "Co", "0020.10", ((V, "mission_id"),), "dli", "text (NUL stripped by the codec); else the configured mission id", 21683),
    _r(4, "Platform Tail Number", False, "Co", "0020.09", ((V, "tail_number"),), "dli", "text", 21684),
    _r(5, "Platform Heading Angle", True, "D&C", "0101.16", ((I, "psi"),), "dli", "Psi rad -> deg, mod 360", 21685),
    _r(6, "Platform Pitch Angle", True, "D&C", "0101.15", ((I, "theta"),), "dli", "Theta rad -> deg (+-20; beyond: error indicator + tag 90)", 21686),
    _r(7, "Platform Roll Angle", True, "D&C", "0101.14", ((I, "phi"),), "dli", "Phi rad -> deg (+-50; beyond: error indicator + tag 91)", 21687),
    _r(8, "Platform True Airspeed", False, "Co", "0102.06", ((A, "true_airspeed"),), "dli", "m/s -> m/s (KLV 0..255 m/s)", 21688),
    _r(9, "Platform Indicated Airspeed", False, "Co", "0102.07", ((A, "indicated_airspeed"),), "dli", "m/s -> m/s (KLV 0..255 m/s)", 21689),
    _r(10, "Platform Designation", False, "Co", "0020.06 & 0020.07", ((V, "vehicle_type"), (V, "vehicle_subtype")), "dli", "Table B1-37 vehicle name (seed L5655-5770, e.g. 14 = 'RQ-7 Shadow 200'); 'VT<type>-<subtype>' where the OCR garbled the number column (IDs 2-6, seed L5665-5675), for 0 Not Identified and reserved IDs; unless configured", 21690),
    _r(11, "Image Source Sensor", True, "D&C", "", ((E, "image_output_state"), (E, "addressed_sensor")), "dli", "0302.09 Image Output State: 1 EO, 2 IR, 3 EO/IR, 4 Payload-Specific; 0 None (seed L11182): omitted; only without 0302.09, 0302.05 Addressed Sensor (0x01 EO, 0x02 IR)", 21691, "D&C but no DLI field printed; 0302.09 (else 0302.05) names the imaging sensor"),
    _r(12, "Image Coordinate System", True, "Co", "", (), "encoder", "'Geodetic WGS84'", 21692),
    _r(13, "Sensor Latitude", True, "D&C", "0101.04", ((I, "latitude"),), "dli", "rad -> deg (the AV position is the sensor position)", 21693),
    _r(14, "Sensor Longitude", True, "D&C", "0101.05", ((I, "longitude"),), "dli", "rad -> deg", 21694),
    _r(15, "Sensor True Altitude", True, "D&C", "0101.06", ((I, "altitude"), (I, "altitude_type"), (A, "barometric_altitude"), (A, "altimeter_setting")), "dli", "m; by 0101.07: 1 baro / 3 WGS-84 geoid = MSL as is; 2 AGL + ground height (terrain source, else terrain_m); 0 pressure: 0102.12 Barometric Altitude, else converted with 0102.11 Altimeter Setting (ISA, seed L7672-7676), else omitted", 21695, "0101.06 is relative to 0101.07 Altitude Type (seed L7753), KLV wants MSL"),
    _r(16, "Sensor Horizontal Field of View", True, "D&C", "0302.13", ((E, "actual_horizontal_field_of_view"),), "dli", "rad -> deg", 21696),
    _r(17, "Sensor Vertical Field of View", True, "D&C", "0302.11", ((E, "actual_vertical_field_of_view"),), "dli", "rad -> deg", 21697),
    _r(18, "Sensor Relative Azimuth Angle", True, "D&C", "0302.12", ((E, "actual_centreline_azimuth_angle"),), "dli", "rad (+ right of the x axis) -> deg mod 360", 21698),
    _r(19, "Sensor Relative Elevation Angle", True, "D&C", "0302.10", ((E, "actual_centreline_elevation_angle"),), "dli", "rad (+ up) -> deg", 21699),
    _r(20, "Sensor Relative Roll Angle", True, "D&C", "0302.14", ((E, "actual_sensor_rotation_angle"),), "dli", "rad (+ clockwise) -> deg mod 360", 21700),
    _r(21, "Slant Range", False, "Co", "", ((E, "reported_range"),), "computed", "0302.21 Reported Range when > 0 (measured), else the boresight's distance to the surface", 21701, "'-' printed although 0302.21 Reported Range exists (seed L11230)"),
    _r(22, "Target Width", True, "Co", "", (), "computed", "2 * slant range * tan(HFOV / 2)", 21702),
    _r(23, "Frame Center Latitude", True, "Co", "0302.16", ((E, "latitude_of_image_centre"), (E, "image_position")), "dli", "rad -> deg when 0302.15 Image Position = 1 (seed L11204), else computed", 21703),
    _r(24, "Frame Center Longitude", True, "Co", "0302.17", ((E, "longitude_of_image_centre"), (E, "image_position")), "dli", "rad -> deg when 0302.15 = 1, else computed", 21704),
    _r(25, "Frame Center Elevation", True, "Co", "0302.18", ((E, "altitude"), (E, "image_position")), "dli", "m above the geoid (MSL) when 0302.15 = 1, else computed (terrain height)", 21705),
    _r(26, "Offset Corner Latitude Point 1", False, "Co", "", (), "computed", "corner 1 (upper left) - frame centre, deg, when every offset fits +-0.075 deg; else tags 82-89", 21706),
    _r(27, "Offset Corner Longitude Point 1", False, "Co", "", (), "computed", "as 26", 21707),
    _r(28, "Offset Corner Latitude Point 2", False, "Co", "", (), "computed", "corner 2 (upper right)", 21708),
    _r(29, "Offset Corner Longitude Point 2", False, "Co", "", (), "computed", "as 28", 21709),
    _r(30, "Offset Corner Latitude Point 3", False, "Co", "", (), "computed", "corner 3 (lower right)", 21710),
    _r(31, "Offset Corner Longitude Point 3", False, "Co", "", (), "computed", "as 30", 21711),
    _r(32, "Offset Corner Latitude Point 4", False, "Co", "", (), "computed", "corner 4 (lower left)", 21712),
    _r(33, "Offset Corner Longitude Point 4", False, "Co", "", (), "computed", "as 32", 21713),
    _r(34, "Icing Detected", False, "D&C", "", (), "none", "no DLI field: omitted", 21714, "D&C with an empty DLI cell: no DLI message in the table's scope reports icing"),
    _r(35, "Wind Direction", False, "Co", "0102.09 & 0102.10", ((A, "u_wind"), (A, "v_wind")), "dli", "direction the wind comes FROM: atan2(-V, -U) deg mod 360 (U north, V east components of the wind vector)", 21715),
    _r(36, "Wind Speed", False, "Co", "0102.09 & 0102.10", ((A, "u_wind"), (A, "v_wind")), "dli", "hypot(U, V) m/s", 21716),
    _r(37, "Static Pressure", False, "D&C", "0102.14", ((A, "pressure_altitude"),), "dli", "ISA: 1013.25 * (1 - 2.25577e-5 h)^5.25588 mbar (h <= 11 km; above: 226.32 exp(-(h - 11000) / 6341.62))", 21717, "a derivation from pressure altitude, not a copy"),
    _r(38, "Density Altitude", False, "D&C", "0102.08 & 0102.14", ((A, "outside_air_temp"), (A, "pressure_altitude")), "dli", "ISA: density from the static pressure and OAT, then the ISA altitude of that density", 21718),
    _r(39, "Outside Air Temperature", False, "D&C", "0102.08", ((A, "outside_air_temp"),), "dli", "K -> deg C, rounded (int8)", 21719),
    _r(40, "Target Location Latitude", False, "Co", "", (), "none", "no source", 21720),
    _r(41, "Target Location Longitude", False, "Co", "", (), "none", "no source", 21721),
    _r(42, "Target Location Elevation", False, "Co", "", (), "none", "no source", 21722),
    _r(43, "Target Track Gate Width", False, "Co", "", (), "none", "no source", 21723),
    _r(44, "Target Track Gate Height", False, "Co", "", (), "none", "no source", 21724),
    _r(45, "Target Error Estimate - CE90", False, "Co", "", (), "none", "no source", 21725),
    _r(46, "Target Error Estimate - LE90", False, "Co", "", (), "none", "no source (OCR prints 'LE9O')", 21726),
    _r(47, "Generic Flag Data 01", False, "Co", "", (), "none", "no source", 21727),
    _r(48, "Security Local Metadata Set", False, "Co", "", (), "config", "ST 0102 set from the plan / mission classification (default UNCLASSIFIED)", 21728),
    _r(49, "Differential Pressure", False, "D&C", "0102.07", ((A, "indicated_airspeed"),), "dli", "impact pressure of IAS (taken as CAS), ISA sea level: p0 ((1 + 0.2 (V/a0)^2)^3.5 - 1) mbar", 21729, "a derivation from indicated airspeed, not a copy"),
    _r(50, "Platform Angle of Attack", False, "D&C", "0102.04", ((A, "angle_of_attack"),), "dli", "rad -> deg (+-20; beyond: error indicator + tag 92)", 21730),
    _r(51, "Platform Vertical Speed", False, "D&C", "0101.10", ((I, "w_speed"),), "dli", "-W_Speed (DLI + down, KLV + up) m/s", 21731),
    _r(52, "Platform Sideslip Angle", False, "D&C", "0102.05", ((A, "angle_of_sideslip"),), "dli", "rad -> deg (+-20; beyond: error indicator + tag 93)", 21732),
    _r(53, "Airfield Barometric Pressure", False, "Co", "", (), "none", "no source", 21733),
    _r(54, "Airfield Elevation", False, "Co", "", (), "none", "no source", 21734),
    _r(55, "Relative Humidity", False, "Co", "", (), "none", "no source", 21735),
    _r(56, "Platform Ground Speed", False, "D&C", "0102.17 & 0102.18", ((A, "u_ground"), (A, "v_ground")), "dli", "hypot(U_Ground, V_Ground) m/s", 21736),
    _r(57, "Ground Range", False, "Co", "", (), "computed", "geodesic from the sensor's nadir to the frame centre", 21737),
    _r(58, "Platform Fuel Remaining", False, "D&C", "0104.16", ((O, "current_propulsion_energy_level"), (VEHICLE_CONFIG, "propulsion_fuel_capacity")), "dli", "% of usable energy * 0100.06 Propulsion Fuel Capacity kg (#3000, seed L6765; configured capacity overrides); omitted without either", 21738, "DLI gives a percentage (seed L6932), KLV kilograms"),
    _r(59, "Platform Call Sign", False, "Co", "0020.08", ((V, "atc_call_sign"),), "dli", "text", 21739, "printed 0020.08 is Owning Country Code (seed L5984); the call sign is 0020.11 ATC Call Sign (seed L5998)"),
    _r(60, "Weapon Load", False, "Co", "", (), "none", "no source", 21740),
    _r(61, "Weapon Fired", False, "Co", "", (), "none", "no source", 21741),
    _r(62, "Laser PRF Code", False, "Co", "0302.24", ((E, "laser_designator_code"),), "dli", "the STANAG 5516 laser code as is", 21742),
    _r(63, "Sensor Field of View Name", False, "Co", "", (), "none", "no source", 21743),
    _r(64, "Platform Magnetic Heading", False, "D&C", "0101.16 & 0101.20", ((I, "psi"), (I, "magnetic_variation")), "dli", "Psi - Magnetic Variation (true = magnetic + variation, seed L7792), deg mod 360", 21744),
    _r(65, "UAS LDS Version Number", False, "D&C", "", (), "encoder", "the codec's ST 0601 version", 21745),
    _r(66, "Target Location Covariance Matrix", False, "", "", (), "none", "deprecated in ST 0601: never written", 21746, "no interface printed (seed L21746-21748); ST 0601 deprecates tag 66"),
    _r(67, "Alternate Platform Latitude", False, "D&C", "", (), "none", "no source", 21749),
    _r(68, "Alternate Platform Longitude", False, "D&C", "", (), "none", "no source", 21750),
    _r(69, "Alternate Platform Altitude", False, "D&C", "", (), "none", "no source", 21751),
    _r(70, "Alternate Platform Name", False, "D&C", "", (), "none", "no source", 21752),
    _r(71, "Alternate Platform Heading", False, "D&C", "", (), "none", "no source", 21753),
    _r(72, "Event Start Time - UTC", False, "Co", "", (), "none", "no source (mission start is not in the telemetry)", 21754),
)
# fmt: on

ROW_BY_TAG: dict[int, MappingRow] = {r.tag: r for r in ROWS}


def _uid(msg_type: int, key: str) -> str:
    from gateway.dli_upload.database import load_database

    return load_database().by_type(msg_type).field(key).uid


def dli_uids(row: MappingRow) -> list[str]:
    """The DLI unique identifiers (``PPPP.FF``) a row reads."""
    return [_uid(mt, k) for mt, k in row.fields]


#: tag -> (printed DLI, used DLI, why): the table's errata and gaps
ERRATA: dict[int, tuple[str, str, str]] = {
    r.tag: (r.printed or "-", " & ".join(dli_uids(r)) or "-", r.erratum) for r in ROWS if r.erratum
}

IMAGE_SOURCE = {1: "EO", 2: "IR", 3: "EO/IR", 4: "Payload-Specific"}
#: 0302.05 Addressed Sensor bits (seed L11167): the fallback for tag 11 without 0302.09
ADDRESSED_SOURCE = {
    1: "EO",
    2: "IR",
    3: "EO/IR",
    4: "Payload-Specific",
    5: "EO",
    6: "IR",
    7: "EO/IR",
}


#: Table B1-37 Vehicle Type IDs (seed L5655-5770) whose names the OCR kept legible, for tag
#: 10. IDs 2-6 are left out: their number column is garbled (seed L5665-5675 "ol |lw]DN") so
#: which of the five names printed there belongs to which ID cannot be read; 0 is "Not
#: Identified" and 46, 47, 70+ are reserved. Obvious OCR slips are corrected: 38 "Tier Il" ->
#: "Tier II", 45 "FCS Class |" -> "FCS Class I", 65 "A -160" -> "A-160".
VEHICLE_TYPE_NAMES: dict[int, str] = {
    1: "BAMS UAV",
    7: "Grasshopper",
    8: "Moyen Duc",
    9: "Petit Duc",
    10: "Phoenix",
    11: "MQ-1 Predator A",
    12: "MQ-9 Predator B",
    13: "Ranger",
    14: "RQ-7 Shadow 200",
    15: "Sperwer",
    16: "Sperwer LE",
    17: "RQ-2B Pioneer",
    18: "Eagle Eye",
    19: "RQ-5 Hunter",
    20: "GHMD (Navy)",
    21: "Mucke",
    22: "Luna",
    23: "KzO",
    24: "Taifun",
    25: "Fledermaus",
    26: "Falco",
    27: "Nibbo",
    28: "Hermes 180",
    29: "Hermes 450",
    30: "RQ-4B Global Hawk B",
    31: "Sky Warrior ER/MP (Extended Range/Multi-Purpose) (Army)",
    32: "ScanEagle A15",
    33: "Vigilante 496",
    34: "Vigilante 502",
    35: "CamCopter S100",
    36: "Little Bird",
    37: "Neuron",
    38: "Tier II (USMC)",
    39: "RQ-14A - Dragon Eye",
    40: "Silver Fox",
    41: "SkyLark",
    42: "Kestrel",
    43: "Voyeur",
    44: "Coyote",
    45: "FCS Class I (YRQ-16A)",
    48: "RQ-11A - Raven-B",
    49: "Spyhawk",
    50: "Wasp",
    51: "Puma",
    52: "Aerosonde",
    53: "ScanEagle A20",
    54: "Sky-X",
    55: "Lince",
    56: "Cobra",
    57: "N-UCAS",
    58: "Killer Bee",
    59: "FCS Class IV (MQ-8B - Army)",
    60: "GoldenEye 50",
    61: "GoldenEye 80",
    62: "Excalibur",
    63: "Orion",
    64: "STRIX-A",
    65: "A-160",
    66: "A-UAV SR",
    67: "A-UAV FR",
    68: "ORKA",
    69: "Watchkeeper Air Vehicle WK450",
}


def platform_designation(vehicle_type: int, subtype: int | None = None) -> str:
    """Tag 10 for 0020.06/.07: the Table B1-37 name, else ``VT<type>-<subtype>``."""
    name = VEHICLE_TYPE_NAMES.get(int(vehicle_type))
    if name is not None:
        return name
    return f"VT{vehicle_type}" + (f"-{subtype}" if subtype is not None else "")


# ----------------------------------------------------------------------------- ISA helpers

P0_MBAR = 1013.25
T0_K = 288.15
LAPSE = 0.0065
G0 = 9.80665
R_AIR = 287.05287
A0 = 340.294  #: speed of sound at ISA sea level, m/s
RHO0 = 1.225


def isa_pressure_mbar(pressure_altitude_m: float) -> float:
    """ISA static pressure at a pressure altitude (troposphere and lower stratosphere)."""
    h = pressure_altitude_m
    if h <= 11000.0:
        return P0_MBAR * (1.0 - 2.25577e-5 * h) ** 5.25588
    return 226.32 * math.exp(-(h - 11000.0) / 6341.62)


def density_altitude_m(pressure_altitude_m: float, oat_k: float) -> float:
    """ISA altitude whose density equals the air's at this pressure altitude and temperature."""
    p = isa_pressure_mbar(pressure_altitude_m) * 100.0
    rho = p / (R_AIR * oat_k)
    n = G0 / (R_AIR * LAPSE) - 1.0  # 4.2559
    return T0_K / LAPSE * (1.0 - (rho / RHO0) ** (1.0 / n))


def barometric_altitude_m(pressure_altitude_m: float, altimeter_setting_pa: float) -> float:
    """Altitude on an altimeter set to ``altimeter_setting_pa`` (QNH, 0102.11, seed L7672) for
    a pressure altitude (ISA troposphere): the static pressure of the pressure altitude, then
    the ISA height of that pressure over a sea-level pressure of QNH instead of 1013.25 hPa."""
    p = isa_pressure_mbar(pressure_altitude_m) * 100.0
    n = R_AIR * LAPSE / G0  # 0.190263
    return T0_K / LAPSE * (1.0 - (p / altimeter_setting_pa) ** n)


def impact_pressure_mbar(ias_mps: float) -> float:
    """Differential (impact) pressure of a calibrated airspeed, subsonic, ISA sea level."""
    return P0_MBAR * ((1.0 + 0.2 * (ias_mps / A0) ** 2) ** 3.5 - 1.0)


# ----------------------------------------------------------------------------- mapping


@dataclass(slots=True)
class MappingOptions:
    """What the telemetry does not say.

    ``terrain_m``: constant terrain height above the
    ellipsoid for the frame geometry (and for converting AGL altitudes) when ``terrain`` (a
    :class:`gateway.terrain.TerrainSource`) is None or a ray leaves its tiles; ``geoid``: the
    :class:`gateway.terrain.Geoid` for N = HAE - MSL (None: the installation's,
    :func:`gateway.terrain.default_geoid`); ``geoid_offset_m``: a constant N instead (None: the
    geoid model);
    ``corners``: "auto" (offsets 26-33 when they fit,
    else full 82-89), "offset", "full" or "none"; ``classification``: a
    :class:`gateway.model.Classification` for tag 48 (default UNCLASSIFIED)."""

    terrain_m: float = 0.0
    geoid_offset_m: float | None = None
    terrain: Any = None
    geoid: Any = None
    corners: str = "auto"
    classification: Any = None
    mission_id: str | None = None
    platform_designation: str | None = None
    image_source_sensor: str | None = None
    fuel_capacity_kg: float | None = None
    use_reported_image_position: bool = True
    use_reported_range: bool = True
    #: a dynamic message type (#4000, #3009, #3002, #21101) older than this is ignored; #3
    #: Vehicle ID (identity, mission, call sign) never goes stale
    max_age_s: float | None = 10.0
    extra: dict[int, Any] = field(default_factory=dict)  #: fixed items added to every packet

    def undulation(self, lat: float, lon: float) -> float:
        """N (m) at a point: ``geoid_offset_m`` when set, else the geoid model's."""
        if self.geoid_offset_m is not None:
            return float(self.geoid_offset_m)
        if self.geoid is None:
            from gateway.terrain import default_geoid

            self.geoid = self.terrain.geoid if self.terrain is not None else default_geoid()
        return float(self.geoid.undulation(lat, lon))

    def geoid_known(self) -> bool:
        """False when N is the no-grid approximation (0, error up to 107 m)."""
        if self.geoid_offset_m is not None:
            return True
        self.undulation(0.0, 0.0)
        return not getattr(self.geoid, "approximate", False)

    def ground_msl(self, lat: float, lon: float) -> float:
        """Ground height (m MSL) under a point: the terrain source, else ``terrain_m`` - N."""
        if self.terrain is not None:
            h = float(self.terrain.elevation(lat, lon))
            if math.isfinite(h):
                return h
        return self.terrain_m - self.undulation(lat, lon)

    def __post_init__(self) -> None:
        if self.corners not in ("auto", "offset", "full", "none"):
            raise ValidationError(
                "corners must be auto, offset, full or none", field="corners", got=self.corners
            )


def _deg(v: float) -> float:
    return math.degrees(v)


def _deg360(v: float) -> float:
    return math.degrees(v) % 360.0


def _range_pair(items: dict[int, Any], tag: int, full_tag: int, v: float) -> None:
    """``tag`` gets ``v`` when within its range (the tag table's); beyond, ``tag`` gets the
    error indicator and the full-range ``full_tag`` the value (ST 0601 tags 90-93)."""
    if TAGS[tag].lo <= v <= TAGS[tag].hi:
        items[tag] = v
    else:
        items[tag] = ERROR
        items[full_tag] = v


def items_from_state(
    state: TelemetryState, options: MappingOptions | None = None
) -> dict[int, Any]:
    """ST 0601 items (tag -> physical value) for the telemetry ``state`` per :data:`ROWS`,
    without the geometry (see :func:`complete_geometry`) and without tags 1, 2, 48, 65."""
    opt = options or MappingOptions()
    msgs = state.messages
    if opt.max_age_s is not None:
        msgs = {
            t: m
            for t, m in msgs.items()
            if t in (VEHICLE_ID, VEHICLE_CONFIG) or state.ages.get(t, 0.0) <= opt.max_age_s
        }
    ins = msgs.get(INERTIAL, {})
    air = msgs.get(AIR_GROUND, {})
    ops = msgs.get(OPERATING, {})
    vid = msgs.get(VEHICLE_ID, {})
    eo = msgs.get(EO_IR, {})
    cfg = msgs.get(VEHICLE_CONFIG, {})
    out: dict[int, Any] = {12: "Geodetic WGS84"}

    # #3 Vehicle ID: text (0020.xx)
    mission = vid.get("mission_id") or opt.mission_id
    if mission:
        out[3] = mission
    if vid.get("tail_number"):
        out[4] = vid["tail_number"]
    if opt.platform_designation:
        out[10] = opt.platform_designation
    elif vid.get("vehicle_type") is not None:
        out[10] = platform_designation(vid["vehicle_type"], vid.get("vehicle_subtype"))
    if vid.get("atc_call_sign"):
        out[59] = vid["atc_call_sign"]  # erratum: 0020.11, not 0020.08

    # #4000 Inertial States (0101.xx)
    if ins.get("latitude") is not None:
        out[13] = _deg(ins["latitude"])
    if ins.get("longitude") is not None:
        lon = _deg(ins["longitude"])
        out[14] = (lon + 180.0) % 360.0 - 180.0
    alt = ins.get("altitude")
    if alt is not None:
        la, lo = out.get(13, 0.0), out.get(14, 0.0)
        msl = sensor_msl(alt, ins.get("altitude_type"), air, la, lo, opt)
        if msl is not None:
            out[15] = msl
            # tag 75 HAE = MSL + N of the geoid model, omitted when N is not known
            if 13 in out and 14 in out and opt.geoid_known():
                out[75] = msl + opt.undulation(la, lo)
    if ins.get("psi") is not None:
        out[5] = _deg360(ins["psi"])
        if ins.get("magnetic_variation") is not None:
            out[64] = (_deg(ins["psi"]) - _deg(ins["magnetic_variation"])) % 360.0
    if ins.get("theta") is not None:
        _range_pair(out, 6, 90, _deg(ins["theta"]))
    if ins.get("phi") is not None:
        _range_pair(out, 7, 91, _deg(ins["phi"]))
    if ins.get("w_speed") is not None:
        out[51] = -ins["w_speed"]
    if ins.get("u_speed") is not None:
        out[79] = ins["u_speed"]
    if ins.get("v_speed") is not None:
        out[80] = ins["v_speed"]

    # #3009 Air and Ground Relative States (0102.xx)
    if air.get("true_airspeed") is not None:
        out[8] = air["true_airspeed"]
    ias = air.get("indicated_airspeed")
    if ias is not None:
        out[9] = ias
        out[49] = impact_pressure_mbar(ias)
    if air.get("angle_of_attack") is not None:
        _range_pair(out, 50, 92, _deg(air["angle_of_attack"]))
    if air.get("angle_of_sideslip") is not None:
        _range_pair(out, 52, 93, _deg(air["angle_of_sideslip"]))
    oat = air.get("outside_air_temp")
    if oat is not None:
        lim = 1 << (8 * TAGS[39].fixed_len - 1)  # int8: -128..127
        out[39] = max(-lim, min(lim - 1, round(oat - 273.15)))
    u, v = air.get("u_wind"), air.get("v_wind")
    if u is not None and v is not None:
        out[36] = math.hypot(u, v)
        out[35] = math.degrees(math.atan2(-v, -u)) % 360.0 if (u or v) else 0.0
    pa = air.get("pressure_altitude")
    if pa is not None:
        out[37] = isa_pressure_mbar(pa)
        if oat is not None and oat > 0:
            out[38] = density_altitude_m(pa, oat)
    ug, vg = air.get("u_ground"), air.get("v_ground")
    if ug is not None and vg is not None:
        out[56] = math.hypot(ug, vg)

    # #3002 Vehicle Operating States (0104.16)
    lvl = ops.get("current_propulsion_energy_level")
    cap = opt.fuel_capacity_kg
    if cap is None and cfg.get("propulsion_fuel_capacity") is not None:
        cap = float(cfg["propulsion_fuel_capacity"])  # 0100.06 kg (seed L6765)
        if cap < 0:  # "<0: Not Applicable"
            cap = None
    if lvl is not None and cap is not None:
        out[58] = lvl / 100.0 * cap

    # #21101 EO/IR/Laser Operating State (0302.xx)
    ios = eo.get("image_output_state")
    src = opt.image_source_sensor or IMAGE_SOURCE.get(ios or 0)
    # 0302.05 bitmap (0x01 EO, 0x02 IR, 0x04 other) only when 0302.09 is absent: 0302.09 = 0
    # says no image is output (seed L11182), so there is no image source to name
    if not src and ios is None and eo.get("addressed_sensor"):
        src = ADDRESSED_SOURCE.get(eo["addressed_sensor"] & 0x07)
    if src:
        out[11] = src
    for tag, key, conv in (
        (16, "actual_horizontal_field_of_view", _deg),
        (17, "actual_vertical_field_of_view", _deg),
        (18, "actual_centreline_azimuth_angle", _deg360),
        (19, "actual_centreline_elevation_angle", _deg),
        (20, "actual_sensor_rotation_angle", _deg360),
    ):
        if eo.get(key) is not None:
            out[tag] = conv(eo[key])
    if opt.use_reported_image_position and eo.get("image_position") == 1:
        if eo.get("latitude_of_image_centre") is not None:
            out[23] = _deg(eo["latitude_of_image_centre"])
        if eo.get("longitude_of_image_centre") is not None:
            out[24] = (_deg(eo["longitude_of_image_centre"]) + 180.0) % 360.0 - 180.0
        if eo.get("altitude") is not None:
            out[25] = eo["altitude"]
    rr = eo.get("reported_range")
    if opt.use_reported_range and rr:
        out[21] = float(rr)
    if eo.get("laser_designator_code") is not None:
        out[62] = int(eo["laser_designator_code"])
    return out


def sensor_msl(
    alt: float,
    atype: int | None,
    air: dict[str, Any],
    lat: float,
    lon: float,
    opt: MappingOptions,
) -> float | None:
    """Tag 15 (MSL) from 0101.06 and its 0101.07 Altitude Type (seed L7753): 1 baro and 3
    WGS-84 (geoid) as is; 2 AGL + the ground height; 0 pressure altitude: #3009's 0102.12
    Barometric Altitude when present, else the pressure altitude corrected with 0102.11
    Altimeter Setting (seed L7672-7676); without either, None (tag 15 omitted: a pressure
    altitude is off MSL by about 8.3 m per hPa of QNH - 1013.25)."""
    if atype == 2:
        return alt + opt.ground_msl(lat, lon)
    if atype == 0:
        if air.get("barometric_altitude") is not None:
            return float(air["barometric_altitude"])
        qnh = air.get("altimeter_setting")
        if qnh:
            return barometric_altitude_m(alt, float(qnh))
        return None
    return alt


def complete_geometry(
    items: dict[int, Any], options: MappingOptions | None = None, *, ground_range: bool = True
) -> dict[int, Any]:
    """Add what Table B2-5.1 leaves to the UCS and ``items`` lacks: frame centre (23-25),
    slant range (21), target width (22), ground range (57; not with ``ground_range`` False,
    which saves its geodesic) and corners (26-33 or 82-89), from the platform (13-15, 5-7 or
    90/91) and sensor (16-20) items. Needs position, heading and the sensor's azimuth and
    elevation; pitch/roll/sensor roll default to 0. In place; returns ``items``."""
    opt = options or MappingOptions()
    need = (13, 14, 15, 5, 18, 19)
    if any(items.get(t) is None for t in need):
        return items

    def val(tag: int, full: int | None = None) -> float:
        v = items.get(tag)
        if v is ERROR or v is None:
            v = items.get(full) if full is not None else None
        return float(v) if isinstance(v, (int, float)) else 0.0

    hfov = items.get(16)
    vfov = items.get(17)
    g = frame_geometry(
        float(items[13]),
        float(items[14]),
        float(items[15]),
        float(items[5]),
        val(6, 90),
        val(7, 91),
        float(items[18]),
        float(items[19]),
        val(20),
        float(hfov) if isinstance(hfov, (int, float)) else None,
        float(vfov) if isinstance(vfov, (int, float)) else None,
        terrain_m=opt.terrain_m,
        geoid_offset_m=opt.undulation(float(items[13]), float(items[14])),
        terrain=opt.terrain,
        ground_range=ground_range,
    )
    c = g.centre
    if c is None:
        return items
    reported = 23 in items and 24 in items
    if not reported:
        items[23] = c.lat
        items[24] = c.lon
        items[25] = c.height - opt.undulation(c.lat, c.lon)
    items.setdefault(21, c.range_m)
    if g.target_width_m is not None:
        items.setdefault(22, min(g.target_width_m, TAGS[22].hi))
    if g.ground_range_m is not None:
        items.setdefault(57, g.ground_range_m)
    if opt.corners == "none" or any(k is None for k in g.corners) or reported:
        return items
    clat, clon = float(items[23]), float(items[24])
    offs = []
    for k in g.corners:
        assert k is not None
        dlon = (k.lon - clon + 180.0) % 360.0 - 180.0
        offs.append((k.lat - clat, dlon))
    lim = TAGS[26].hi  # the offset corners' range (tags 26-33)
    fits = all(abs(a) <= lim and abs(b) <= lim for a, b in offs)
    if opt.corners == "offset" or (opt.corners == "auto" and fits):
        if fits:
            for i, (a, b) in enumerate(offs):
                items[26 + 2 * i] = a
                items[27 + 2 * i] = b
        return items
    for i, k in enumerate(g.corners):
        assert k is not None
        items[82 + 2 * i] = k.lat
        items[83 + 2 * i] = (k.lon + 180.0) % 360.0 - 180.0
    return items


_SECURITY: dict[int, tuple[Any, Raw]] = {}


def security_item(classification: Any = None) -> Raw:
    """Tag 48 (ST 0102 set) for a classification (None: UNCLASSIFIED), encoded once per
    classification object and reused for every packet."""
    c = UNCLASSIFIED if classification is None else classification
    hit = _SECURITY.get(id(c))
    if hit is None or hit[0] is not c:
        if len(_SECURITY) > 64:
            _SECURITY.clear()
        hit = _SECURITY[id(c)] = (c, Raw(encode_security(c)))
    return hit[1]


def packet_items(state: TelemetryState, options: MappingOptions | None = None) -> dict[int, Any]:
    """Every item of the packet for ``state``: mapped, geometry completed, time (tag 2 = the
    state's time) and security (tag 48) set."""
    opt = options or MappingOptions()
    items = complete_geometry(items_from_state(state, opt), opt)
    items[2] = round(state.time * 1e6)
    items[48] = security_item(opt.classification)
    for k, v in opt.extra.items():
        items.setdefault(k, v)
    return items


def encode_state(state: TelemetryState, options: MappingOptions | None = None) -> bytes:
    """One ST 0601 packet for ``state`` (out-of-range values: the tag's error indicator)."""
    return encode_packet(packet_items(state, options), out_of_range="indicator")


class DliPacketSource:
    """A ``packet_for_frame(index, pts)`` for :func:`gateway.klv.st1402.insert_klv`: the
    telemetry of ``series`` at each frame's time, mapped and encoded.

    Frame time = ``start`` (POSIX s; default the first #4000 sample) + (PTS - first PTS) /
    90 kHz, or ``time_of_frame(index, pts)`` when given (live mode: the wall clock).
    """

    def __init__(
        self,
        series: TelemetrySeries,
        *,
        start: float | None = None,
        options: MappingOptions | None = None,
        time_of_frame: Callable[[int, int], float] | None = None,
    ) -> None:
        self.series = series
        self.options = options or MappingOptions()
        self.start = start
        self.time_of_frame = time_of_frame
        self._first_pts: int | None = None
        self.packets = 0
        self.frame_times: list[float] = []

    def frame_time(self, index: int, pts: int) -> float:
        if self.time_of_frame is not None:
            return self.time_of_frame(index, pts)
        if self._first_pts is None:
            self._first_pts = pts
        t0 = self.start if self.start is not None else self.series.start
        if t0 is None:
            t0 = 0.0
        return t0 + pts_diff(pts, self._first_pts) / PTS_CLOCK

    def __call__(self, index: int, pts: int) -> bytes | None:
        t = self.frame_time(index, pts)
        self.frame_times.append(t)
        self.packets += 1
        return encode_state(self.series.at(t), self.options)


def csv_geometry_source(
    path: str | os.PathLike[str],
    *,
    start: float | None = None,
    options: MappingOptions | None = None,
) -> Callable[[int, int], bytes]:
    """The telemetry CSV of :mod:`gateway.klv.csv_source` (ST 0601-level columns), with the
    geometry :func:`complete_geometry` adds where the CSV has no frame centre / corners."""
    from .csv_source import read_telemetry_csv

    opt = options or MappingOptions()
    table = read_telemetry_csv(path)
    t0 = float(table.times[0]) if start is None else float(start)
    first: list[int] = []

    def for_frame(index: int, pts: int) -> bytes:
        if not first:
            first.append(pts)
        t = t0 + pts_diff(pts, first[0]) / PTS_CLOCK
        items: dict[int, Any] = {12: "Geodetic WGS84"}
        items.update(table.at(t))
        complete_geometry(items, opt)
        items[2] = round(t * 1e6)
        items.setdefault(48, security_item(opt.classification))
        for k, v in opt.extra.items():
            items.setdefault(k, v)
        return encode_packet(items, out_of_range="clamp")

    return for_frame


def telemetry_packet_source(
    path: str | os.PathLike[str],
    *,
    start: float | None = None,
    options: MappingOptions | None = None,
    clock: str = "message",
) -> tuple[Callable[[int, int], bytes | None], dict[str, Any]]:
    """``packet_for_frame`` for a telemetry file (``.mcap``: DLI recording; ``.csv``: telemetry
    CSV) and a summary of what was read."""
    from .telemetry import read_mcap_telemetry

    src = os.fspath(path)
    ext = os.path.splitext(src)[1].lower()
    if ext == ".mcap":
        series = read_mcap_telemetry(src, clock=clock)
        return DliPacketSource(series, start=start, options=options), series.summary()
    if ext == ".csv":
        return csv_geometry_source(src, start=start, options=options), {"source": src}
    raise ValidationError(
        "unknown telemetry file type",
        source=src,
        field="--telemetry",
        expected=".mcap (DLI recording) or .csv",
        got=ext or "(no extension)",
    )


def parse_classification(marking: str | None) -> Any:
    """A security marking (``UNCLASSIFIED``, ``NATO SECRET``, ``NR``...) as the model's
    :class:`~gateway.model.Classification` for tag 48; None stays None (the default)."""
    if not marking:
        return None
    from gateway.model import Classification, Level

    try:
        level = Level.parse(marking)
    except ValueError:
        raise ValidationError(
            "unknown classification marking",
            field="--classification",
            rule="ST 0102 item 1 from the plan / mission classification",
            expected="UNCLASSIFIED, RESTRICTED, CONFIDENTIAL, SECRET, TOP SECRET (NATO ...)",
            got=marking,
        ) from None
    system = "NATO" if marking.strip().upper().startswith(("NATO", "COSMIC")) else None
    return Classification(level=level, marking=marking.strip().upper(), system=system)


__all__ = [
    "ADDRESSED_SOURCE",
    "ERRATA",
    "IMAGE_SOURCE",
    "PREFIX_TO_MESSAGE",
    "ROWS",
    "ROW_BY_TAG",
    "DliPacketSource",
    "MappingOptions",
    "MappingRow",
    "complete_geometry",
    "csv_geometry_source",
    "density_altitude_m",
    "dli_uids",
    "encode_state",
    "impact_pressure_mbar",
    "isa_pressure_mbar",
    "items_from_state",
    "packet_items",
    "parse_classification",
    "security_item",
    "telemetry_packet_source",
]
