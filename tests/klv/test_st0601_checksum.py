"""The ST 0601 running 16-bit sum, on every code path."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gateway.klv._checksum import ADLER_MAX, packet_checksum, running_sum_16, running_sum_16_rows


def _reference(data: bytes) -> int:
    s = 0
    for i, b in enumerate(data):
        s += b << 8 if i % 2 == 0 else b
    return s & 0xFFFF


def test_standard_example() -> None:
    assert running_sum_16(bytes.fromhex("060E2B34020081BB")) == 0xB4FD


@pytest.mark.parametrize("n", [0, 1, 2, 3, ADLER_MAX - 1, ADLER_MAX, ADLER_MAX + 1, 2423, 70000])
@pytest.mark.parametrize("fill", [0x00, 0xFF, None])
def test_both_paths_at_the_boundaries(n: int, fill: int | None) -> None:
    data = (
        bytes([fill]) * n
        if fill is not None
        else np.random.default_rng(n).integers(0, 256, n, dtype=np.uint8).tobytes()
    )
    ref = _reference(data)
    assert running_sum_16(data) == ref
    assert running_sum_16(bytearray(data)) == ref and running_sum_16(memoryview(data)) == ref
    assert packet_checksum(data + b"\xaa\xbb") == ref
    assert running_sum_16(b"x" + data + b"y", 1, 1 + n) == ref


@given(st.binary(max_size=1500))
def test_property(data: bytes) -> None:
    assert running_sum_16(data) == _reference(data)


def test_rows() -> None:
    rows = np.random.default_rng(3).integers(0, 256, (50, 163), dtype=np.uint8)
    got = running_sum_16_rows(rows, 161)
    assert got.tolist() == [_reference(r[:161].tobytes()) for r in rows]
