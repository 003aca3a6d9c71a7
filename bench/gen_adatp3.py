"""Synthetic ADatP-3 messages for the parse and ingest benchmarks (not test fixtures).

``generate_ato(n_missions, seed=0)`` writes an ATO of ``n_missions`` UAV/air missions in the
Build 11 layout (TIMEFRAM, TSKCNTRY/SVCTASK/TASKUNIT, AMSNDAT 12-field, MSNACFT with IFF,
AMSNLOC orbits, GTGTLOC targets with DMPI, ROUTE, NARR); ``generate_aco(n_airspaces, seed=0)``
an ACO of ``n_airspaces`` ACMs cycling through POLYGON, CIRCLE, CORRIDOR, AORBIT, RADARC and
GEOLINE shapes with EFFLEVEL and APERIOD. Both are deterministic for a seed, keep every line
within 69 characters and parse strictly with ``gateway.adatp3.parser.parse``.

    .venv/bin/python -m bench.gen_adatp3 ato 10000 > /tmp/ato.txt
"""

from __future__ import annotations

import random
import sys
from collections.abc import Sequence
from datetime import UTC, datetime, timedelta

_MONTHS = ("JAN", "FEB", "MAR", "APR", "MAY", "JUN", "JUL", "AUG", "SEP", "OCT", "NOV", "DEC")
_START = datetime(2026, 12, 13, 6, 0, tzinfo=UTC)


def _dtg(t: datetime, full: bool = False) -> str:
    s = f"{t.day:02d}{t.hour:02d}{t.minute:02d}Z{_MONTHS[t.month - 1]}"
    return s + f"{t.year:04d}" if full else s


def _lats(lat: float, lon: float) -> str:
    def part(v: float, deg: int, hemi: str) -> str:
        a = round(abs(v) * 3600)
        d, r = divmod(a, 3600)
        m, s = divmod(r, 60)
        return f"{d:0{deg}d}{m:02d}{s:02d}{hemi[0] if v >= 0 else hemi[1]}"

    return "LATS:" + part(lat, 2, "NS") + part(lon, 3, "EW")


def _dmpik(lat: float, lon: float) -> str:
    def part(v: float, deg: int, hemi: str) -> str:
        a = round(abs(v) * 60000)
        d, r = divmod(a, 60000)
        return f"{d:0{deg}d}{r // 1000:02d}.{r % 1000:03d}{hemi[0] if v >= 0 else hemi[1]}"

    return "DMPIK:" + part(lat, 2, "NS") + part(lon, 3, "EW")


def _wrap(set_id: str, fields: Sequence[str], width: int = 69) -> str:
    """One linear set on lines of at most ``width`` characters, broken after a ``/``."""
    tokens = [set_id + "/"] + [f + "/" for f in fields]
    tokens[-1] += "/"
    lines: list[str] = []
    cur = ""
    for t in tokens:
        if cur and len(cur) + len(t) > width:
            lines.append(cur)
            cur = ""
        cur += t
    lines.append(cur)
    return "\n".join(lines)


def generate_ato(n_missions: int, seed: int = 0) -> str:
    """An ATO text of ``n_missions`` missions (about 560 bytes each)."""
    rng = random.Random(seed)
    out: list[str] = [
        "EXER/BENCH STRIKE//",
        f"MSGID/ATO/CAOC{seed % 10}/{seed:04d}/DEC/INI//",
        "AMPN/GENERATED ATO FOR BENCHMARKS/",
        "CLASSIFICATION:NATO UNCLASSIFIED//",
        "REF/A/ACO/CAOC1/122100ZDEC2026/0001//",
        "AKNLDG/NO//",
        f"TIMEFRAM/FROM:{_dtg(_START, True)}/TO:{_dtg(_START + timedelta(hours=23, minutes=59), True)}//",
        "HEADING/TASKING//",
    ]
    countries = ("GB", "US", "FR", "DE", "IT", "NL")
    per_unit = 25
    for i in range(n_missions):
        if i % (per_unit * 4) == 0:
            out.append(f"TSKCNTRY/{countries[(i // (per_unit * 4)) % len(countries)]}//")
            out.append("SVCTASK/F//")
        if i % per_unit == 0:
            out.append(
                f"TASKUNIT/{(i // per_unit) % 900 + 1:03d}SQN/ICAO:K{(i // per_unit) % 26 + 65:c}AA//"
            )
        t0 = _START + timedelta(minutes=rng.randrange(0, 18 * 60))
        t1 = t0 + timedelta(minutes=rng.randrange(60, 300))
        lat = 30 + rng.random() * 20
        lon = -120 + rng.random() * 30
        msn = f"U{i:06d}"
        out.append(
            _wrap(
                "AMSNDAT",
                ["N", msn, "-", f"P{i % 500:03d}", "-", rng.choice(("ISR", "RECCE", "AI", "CAS")),
                 "-", "-", "DEPLOC:KINS", _dtg(t0), "ARRLOC:KINS", _dtg(t1)],
            )
        )  # fmt: skip
        out.append(
            _wrap(
                "MSNACFT",
                ["1", "ACTYP:MQ9B", f"HAWK {i % 100:02d}", "EOIR", "-", "-",
                 f"1{rng.randrange(8)}{rng.randrange(4)}", f"2{rng.randrange(8**4):04o}",
                 f"3{rng.randrange(8**4):04o}"],
            )
        )  # fmt: skip
        alt = rng.randrange(50, 300)
        out.append(
            _wrap(
                "AMSNLOC",
                [_dtg(t0 + timedelta(minutes=30)), _dtg(t1 - timedelta(minutes=30)),
                 f"ORBIT {i % 1000:03d}", f"{alt:03d}", "1", "ORBIT",
                 _lats(lat, lon), _lats(lat + 0.1, lon + 0.2)],
            )
        )  # fmt: skip
        if i % 3 == 0:
            out.append(
                _wrap(
                    "GTGTLOC",
                    ["P", f"TOT:{_dtg(t0 + timedelta(minutes=60))}", f"NET:{_dtg(t0 + timedelta(minutes=55))}",
                     f"NLT:{_dtg(t0 + timedelta(minutes=65))}", f"TARGET {i}", f"ID:T{i:07d}",
                     "NONSHIP:BRIDGE", f"DP{i % 100:02d}", "CENTER SPAN", _dmpik(lat + 0.05, lon + 0.05),
                     "W84", "1200FT", "-", "-", "1", "OBSERVE"],
                )
            )  # fmt: skip
        out.append(
            _wrap(
                "ROUTE", ["-", "ICAO:KINS", "-", "-", f"NAME:WP{i % 97:02d}", "-", "-", "ICAO:KINS"]
            )
        )
        if i % 5 == 0:
            out.append(f"NARR/MISSION {msn} REMARKS: REPORT ON CHANNEL {i % 20}/ CHECK IN//")
    out.append("HEADING/ATO SPECIAL INSTRUCTIONS (SPINS)//")
    out.append("GENTEXT/AIRSPACE CONTROL INFORMATION/REMAIN WITHIN THE ROZ//")
    return "\n".join(out) + "\n"


def generate_aco(n_airspaces: int, seed: int = 0) -> str:
    """An ACO text of ``n_airspaces`` ACMs of every modelled shape."""
    rng = random.Random(seed + 1_000_003)
    out: list[str] = [
        "EXER/BENCH STRIKE//",
        f"MSGID/ACO/CAOC{seed % 10}/{seed:04d}/DEC/INI//",
        "AMPN/GENERATED ACO FOR BENCHMARKS/",
        "CLASSIFICATION:NATO UNCLASSIFIED//",
        "ACOID/BENCH/13A//",
        "GEODATUM/W84//",
        f"PERIOD/{_dtg(_START, True)}/{_dtg(_START + timedelta(hours=23, minutes=59), True)}//",
    ]
    shapes = ("POLYGON", "CIRCLE", "CORRIDOR", "ORBIT", "RADARC", "LINE")
    for i in range(n_airspaces):
        shape = shapes[i % len(shapes)]
        lat = 30 + rng.random() * 20
        lon = -120 + rng.random() * 30
        acm = {"CORRIDOR": "CORRTE", "LINE": "CORRTE"}.get(shape, "ROZ")
        use = "UAV" if i % 2 == 0 else rng.choice(("NFA", "BDZ", "AIRRTE", "RECCE"))
        out.append(_wrap("ACMID", [f"ACM:{acm}", f"NAME:ACM {i:05d}", shape, f"USE:{use}"]))
        out.append("GEODATUM/W84//")
        if shape == "POLYGON":
            n = rng.randrange(4, 12)
            pts = [_lats(lat + 0.2 * (k % 3), lon + 0.15 * k) for k in range(n)]
            out.append(_wrap("POLYGON", pts))
        elif shape == "CIRCLE":
            out.append(_wrap("CIRCLE", [_lats(lat, lon), f"{rng.randrange(2, 40)}.5KM"]))
        elif shape == "CORRIDOR":
            out.append(
                _wrap(
                    "CORRIDOR",
                    [
                        "5.5KM",
                        _lats(lat, lon),
                        _lats(lat + 0.3, lon + 0.4),
                        _lats(lat + 0.5, lon + 1),
                    ],
                )
            )
        elif shape == "ORBIT":
            out.append(_wrap("AORBIT", [_lats(lat, lon), _lats(lat, lon + 0.3), "20KM", "C"]))
        elif shape == "RADARC":
            out.append(_wrap("RADARC", [_lats(lat, lon), "010T", "080T", "5KM", "40KM"]))
        else:
            out.append(
                _wrap(
                    "GEOLINE",
                    ["2NM", _lats(lat, lon), _lats(lat + 0.1, lon + 0.1), _lats(lat + 0.2, lon)],
                )
            )
        lo = rng.randrange(0, 100)
        out.append(f"EFFLEVEL/FLFL:FL{lo:03d}-FL{lo + rng.randrange(20, 200):03d}//")
        t0 = _START + timedelta(minutes=rng.randrange(0, 12 * 60))
        out.append(
            f"APERIOD/DISCRETE/{_dtg(t0)}/{_dtg(t0 + timedelta(minutes=rng.randrange(30, 600)))}//"
        )
        out.append("NARR/----------//")
    return "\n".join(out) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 2 or args[0] not in ("ato", "aco"):
        print("usage: python -m bench.gen_adatp3 ato|aco COUNT [SEED]", file=sys.stderr)
        return 2
    n = int(args[1])
    seed = int(args[2]) if len(args) > 2 else 0
    sys.stdout.write(generate_ato(n, seed) if args[0] == "ato" else generate_aco(n, seed))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
