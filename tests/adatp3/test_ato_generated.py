"""The benchmark inputs (bench/gen_adatp3.py) are deterministic, strict-clean and decode fully."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bench.gen_adatp3 import generate_aco, generate_ato
from gateway.adatp3.decode import decode
from gateway.adatp3.parser import parse
from gateway.model import AirspaceControlOrder, AirTaskingOrder


def test_generated_ato() -> None:
    text = generate_ato(120, seed=3)
    assert text == generate_ato(120, seed=3) and text != generate_ato(120, seed=4)
    assert max(len(line) for line in text.splitlines()) <= 69
    msg = parse(text, strict=True)
    a = decode(msg, strict=True)
    assert isinstance(a, AirTaskingOrder) and msg.warnings == []
    assert len(a.missions) == 120 and len({m.mission_number for m in a.missions}) == 120
    assert sum(len(m.targets) for m in a.missions) == 40  # every third mission has a target
    assert all(m.aircraft[0].iff.mode3 and len(m.locations[0].points) == 2 for m in a.missions)


def test_generated_aco() -> None:
    text = generate_aco(60, seed=1)
    assert text == generate_aco(60, seed=1)
    a = decode(parse(text, strict=True), strict=True)
    assert isinstance(a, AirspaceControlOrder) and len(a.airspaces) == 60
    assert {s.shape.value for s in a.airspaces} == {
        "POLYGON",
        "CIRCLE",
        "CORRIDOR",
        "ORBIT",
        "RADARC",
        "LINE",
    }
    assert all(s.lower is not None and s.periods for s in a.airspaces)
