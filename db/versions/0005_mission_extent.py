"""tasking: each mission's point extent (min/max latitude and longitude), indexed, backfilled

The columns are the SQL prefilter of the missions' bbox filter (gateway/store/queries.py):
the extent of every point of the mission (DEPLOC / ARRLOC positions, AMSNLOC points, target
DMPIs, route points), NULL when it has none. Existing missions are filled from their rows.

Revision ID: 0005_mission_extent
Revises: 0004_dangling_refs
Create Date: 2026-12-13
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import sqlalchemy as sa
from alembic import op

revision: str = "0005_mission_extent"
down_revision: str | None = "0004_dangling_refs"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_COLS = (
    ("points_min_lat", "least latitude of the mission's points, deg"),
    ("points_max_lat", "greatest latitude of the mission's points, deg"),
    ("points_min_lon", "least longitude of the mission's points, deg"),
    ("points_max_lon", "greatest longitude of the mission's points, deg"),
)
_CHUNK = 5000


def upgrade() -> None:
    with op.batch_alter_table("mission", schema=None) as batch_op:
        for name, comment in _COLS:
            batch_op.add_column(sa.Column(name, sa.Float(), nullable=True, comment=comment))
    _backfill(op.get_bind())
    with op.batch_alter_table("mission", schema=None) as batch_op:
        batch_op.create_index(
            "ix_mission_points_extent",
            ["points_min_lon", "points_max_lon", "points_min_lat", "points_max_lat"],
            unique=False,
        )
    op.create_index(
        "ix_mission_points_lon_span",
        "mission",
        [sa.text("(points_max_lon - points_min_lon)")],
        unique=False,
    )


def _backfill(conn: Any) -> None:
    """The extent of each stored mission, from the same values its rows hold (the AMSNLOC
    points are GeoJSON text, read as gateway.store.convert.points_from_geojson reads them)."""
    hi = conn.execute(sa.text("SELECT max(id) FROM mission")).scalar()
    if hi is None:
        return
    upd = sa.text(
        "UPDATE mission SET points_min_lat = :a, points_max_lat = :b, "
        "points_min_lon = :c, points_max_lon = :d WHERE id = :id"
    )
    for lo in range(0, int(hi) + 1, _CHUNK):
        rng = {"lo": lo, "hi": lo + _CHUNK}
        pts: dict[int, list[tuple[float, float]]] = {}

        def add(rows: Any, pts: dict[int, list[tuple[float, float]]] = pts) -> None:
            for mid, lat, lon in rows:
                if lat is not None and lon is not None:
                    pts.setdefault(int(mid), []).append((lat, lon))

        add(
            conn.execute(
                sa.text(
                    "SELECT id, departure_lat, departure_lon FROM mission "
                    "WHERE id >= :lo AND id < :hi"
                ),
                rng,
            )
        )
        add(
            conn.execute(
                sa.text(
                    "SELECT id, recovery_lat, recovery_lon FROM mission "
                    "WHERE id >= :lo AND id < :hi"
                ),
                rng,
            )
        )
        add(
            conn.execute(
                sa.text(
                    "SELECT mission_id, dmpi_lat, dmpi_lon FROM mission_target "
                    "WHERE mission_id >= :lo AND mission_id < :hi"
                ),
                rng,
            )
        )
        add(
            conn.execute(
                sa.text(
                    "SELECT mission_id, lat, lon FROM mission_route_point "
                    "WHERE mission_id >= :lo AND mission_id < :hi"
                ),
                rng,
            )
        )
        located = conn.execute(
            sa.text(
                "SELECT mission_id, points FROM mission_location "
                "WHERE mission_id >= :lo AND mission_id < :hi AND points IS NOT NULL"
            ),
            rng,
        )
        for mid, text in located:
            if not text:
                continue
            g = json.loads(text)
            coords = g.get("coordinates") or []
            if g.get("type") == "Point":
                coords = [coords]
            add((mid, c[1], c[0]) for c in coords)
        rows = []
        for mid, ps in pts.items():
            lats = [p[0] for p in ps]
            lons = [p[1] for p in ps]
            rows.append({"id": mid, "a": min(lats), "b": max(lats), "c": min(lons), "d": max(lons)})
        if rows:
            conn.execute(upd, rows)


def downgrade() -> None:
    op.drop_index("ix_mission_points_lon_span", table_name="mission")
    op.drop_index("ix_mission_points_extent", table_name="mission")
    # ALTER TABLE ... DROP COLUMN in place (SQLite >= 3.35 too): a batch copy of the table
    # would drop the old one, and with foreign keys on that deletes every row under it
    for name, _ in reversed(_COLS):
        op.execute(sa.text(f"ALTER TABLE mission DROP COLUMN {name}"))
