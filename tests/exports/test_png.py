"""PNG map: a real PNG of the requested size, not blank, conflicts drawn in their colours."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from gateway.exports.png import render_png

from ._scene import scene


def _img(data: bytes) -> np.ndarray:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def _share(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 12) -> float:
    d = np.abs(img.astype(int) - np.array(rgb)).max(axis=2)
    return float((d <= tol).mean())


@pytest.fixture(scope="module")
def rendered() -> np.ndarray:
    plan, spaces, conflicts = scene()
    return _img(render_png(plan, spaces, conflicts, width_px=1200, height_px=900, dpi=120))


def test_size_and_not_blank(rendered: np.ndarray) -> None:
    assert rendered.shape == (900, 1200, 3)
    assert rendered.std() > 10
    assert _share(rendered, (255, 255, 255)) < 0.95


def test_conflict_colours_present_only_with_conflicts(rendered: np.ndarray) -> None:
    red = (0xD6, 0x27, 0x28)
    green = (0x2C, 0xA0, 0x2C)
    assert _share(rendered, red) > 0.0005
    assert _share(rendered, green) > 0.0002
    plan, spaces, _ = scene()
    quiet = _img(render_png(plan, spaces, [], width_px=1200, height_px=900, dpi=120))
    # the classification banner is a different red (#c8102e); conflicts' red is gone
    assert _share(quiet, red) < _share(rendered, red) / 5


def test_default_size_and_empty_plan() -> None:
    plan, spaces, conflicts = scene()
    img = _img(render_png(plan, spaces, conflicts))
    assert img.shape == (1200, 1600, 3)
    plan.routes = []
    img = _img(render_png(plan, spaces, []))  # airspaces only: still a map
    assert img.shape == (1200, 1600, 3) and img.std() > 5
