"""tasking: messages, rejections, ATO tasking tree, ACO airspaces

Revision ID: 0001_tasking
Revises: (none)
Create Date: 2026-12-13
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0001_tasking"
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "message",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column(
            "sha256",
            sa.String(length=64),
            nullable=False,
            comment="SHA-256 (hex) of the raw text as received; one row per text",
        ),
        sa.Column(
            "source",
            sa.String(),
            nullable=True,
            comment="where the text came from (file path, peer, upload name)",
        ),
        sa.Column(
            "start_line",
            sa.Integer(),
            nullable=True,
            comment="1-based line of the message's first line in its source",
        ),
        sa.Column(
            "raw_text", sa.Text(), nullable=False, comment="the message text exactly as received"
        ),
        sa.Column("size_bytes", sa.Integer(), nullable=False, comment="UTF-8 size of raw_text"),
        sa.Column(
            "kind",
            sa.String(),
            nullable=False,
            comment="what it decoded to: ato, aco, airtask or generic",
        ),
        sa.Column(
            "identifier", sa.String(), nullable=False, comment="MSGID f1: ATO, ACO, MISREP ..."
        ),
        sa.Column("originator", sa.String(), nullable=False, comment="MSGID f2 originator"),
        sa.Column("serial", sa.String(), nullable=True, comment="MSGID f3 message serial"),
        sa.Column("month", sa.String(), nullable=True, comment="MSGID f4 month name"),
        sa.Column(
            "qualifier",
            sa.String(),
            nullable=True,
            comment="MSGID f5 qualifier: INI, CHG, UPD, AMP ...",
        ),
        sa.Column(
            "qualifier_serial",
            sa.Integer(),
            nullable=True,
            comment="MSGID f6 serial number of the qualifier",
        ),
        sa.Column("exercise", sa.String(), nullable=True, comment="EXER f1 nickname"),
        sa.Column("operation", sa.String(), nullable=True, comment="OPER f1 codeword"),
        sa.Column(
            "classification_marking",
            sa.String(),
            nullable=True,
            comment="classification marking exactly as found in the message",
        ),
        sa.Column(
            "classification_level",
            sa.String(),
            nullable=True,
            comment="parsed level: UNCLASSIFIED, RESTRICTED, CONFIDENTIAL, SECRET ...",
        ),
        sa.Column(
            "classification",
            sa.JSON(),
            nullable=True,
            comment="the whole parsed marking: level, marking, releasable_to, caveats, system",
        ),
        sa.Column(
            "acknowledge",
            sa.Boolean(),
            nullable=False,
            comment="AKNLDG/YES: the sender asks for acknowledgement",
        ),
        sa.Column(
            "period_start",
            sa.DateTime(timezone=True),
            nullable=True,
            comment="TIMEFRAM/PERIOD start (UTC)",
        ),
        sa.Column(
            "period_end",
            sa.DateTime(timezone=True),
            nullable=True,
            comment="TIMEFRAM/PERIOD end (UTC)",
        ),
        sa.Column(
            "as_of", sa.DateTime(timezone=True), nullable=True, comment="TIMEFRAM ASOF (UTC)"
        ),
        sa.Column(
            "area", sa.String(), nullable=True, comment="ACOID f1 name of the area of validity"
        ),
        sa.Column("area_serial", sa.String(), nullable=True, comment="ACOID f2 ACO serial"),
        sa.Column("datum", sa.String(), nullable=True, comment="GEODATUM of the message"),
        sa.Column(
            "general_text",
            sa.JSON(),
            nullable=True,
            comment="GENTEXT sections as [heading, text] pairs",
        ),
        sa.Column(
            "received_at",
            sa.DateTime(timezone=True),
            nullable=False,
            comment="when it was received",
        ),
        sa.Column(
            "status",
            sa.String(),
            nullable=False,
            comment="stored, amended, superseded, cancelled, rejected",
        ),
        sa.Column(
            "status_changed_at",
            sa.DateTime(timezone=True),
            nullable=True,
            comment="when status last changed after receipt",
        ),
        sa.Column(
            "warnings",
            sa.JSON(),
            nullable=False,
            comment="warnings of lenient parsing and of ingest, as objects",
        ),
        sa.Column(
            "supersedes_id",
            sa.Integer(),
            nullable=True,
            comment="the earlier version this CHG/UPD/AMP message amends or replaces",
        ),
        sa.Column(
            "superseded_by_id",
            sa.Integer(),
            nullable=True,
            comment="the later version that replaced this one",
        ),
        sa.Column(
            "corrects_id",
            sa.Integer(),
            nullable=True,
            comment="for MSGCORRCANX: the message it corrects or cancels",
        ),
        sa.CheckConstraint(
            "status IN ('stored', 'amended', 'superseded', 'cancelled', 'rejected')",
            name=op.f("ck_message_status"),
        ),
        sa.ForeignKeyConstraint(
            ["corrects_id"],
            ["message.id"],
            name=op.f("fk_message_corrects_id_message"),
            ondelete="SET NULL",
        ),
        sa.ForeignKeyConstraint(
            ["superseded_by_id"],
            ["message.id"],
            name=op.f("fk_message_superseded_by_id_message"),
            ondelete="SET NULL",
        ),
        sa.ForeignKeyConstraint(
            ["supersedes_id"],
            ["message.id"],
            name=op.f("fk_message_supersedes_id_message"),
            ondelete="SET NULL",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_message")),
        sa.UniqueConstraint("sha256", name="uq_message_sha256"),
        comment="Every message the gateway took, with its raw text and MSGID fields.",
    )
    with op.batch_alter_table("message", schema=None) as batch_op:
        batch_op.create_index(
            "ix_message_key", ["identifier", "originator", "serial"], unique=False
        )
        batch_op.create_index("ix_message_status", ["status"], unique=False)

    op.create_table(
        "message_rejection",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column(
            "received_at",
            sa.DateTime(timezone=True),
            nullable=False,
            comment="when it was received",
        ),
        sa.Column("source", sa.String(), nullable=True, comment="where it came from"),
        sa.Column(
            "start_line",
            sa.Integer(),
            nullable=True,
            comment="1-based line of the message's first line in its source",
        ),
        sa.Column(
            "sha256",
            sa.String(length=64),
            nullable=False,
            comment="SHA-256 (hex) of the full input",
        ),
        sa.Column(
            "raw_text",
            sa.Text(),
            nullable=False,
            comment="the text as received (only its head when over the size limit)",
        ),
        sa.Column(
            "truncated",
            sa.Boolean(),
            nullable=False,
            comment="true when raw_text holds only the head of the input",
        ),
        sa.Column(
            "size_bytes", sa.Integer(), nullable=False, comment="size of the full input in bytes"
        ),
        sa.Column("identifier", sa.String(), nullable=True, comment="MSGID f1 when readable"),
        sa.Column("originator", sa.String(), nullable=True, comment="MSGID f2 when readable"),
        sa.Column("serial", sa.String(), nullable=True, comment="MSGID f3 when readable"),
        sa.Column(
            "errors",
            sa.JSON(),
            nullable=False,
            comment="the errors, as GatewayError.to_dict() objects",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_message_rejection")),
        comment="Received input that was rejected, with its raw text and errors.",
    )
    with op.batch_alter_table("message_rejection", schema=None) as batch_op:
        batch_op.create_index("ix_message_rejection_sha256", ["sha256"], unique=False)

    op.create_table(
        "airspace",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("message_id", sa.Integer(), nullable=False, comment="owning ACO"),
        sa.Column("seq", sa.Integer(), nullable=False, comment="order of the ACM in its message"),
        sa.Column("name", sa.String(), nullable=False, comment="ACMID NAME: or DESIG: value"),
        sa.Column("identifier_kind", sa.String(), nullable=False, comment="NAME or DESIG"),
        sa.Column(
            "acm_type", sa.String(), nullable=False, comment="ACMID ACM: type (ROZ, ROA ...)"
        ),
        sa.Column("usages", sa.JSON(), nullable=False, comment="ACMID USE: values"),
        sa.Column("shape", sa.String(), nullable=False, comment="shape word (POLYGON, CIRCLE ...)"),
        sa.Column(
            "geometry",
            sa.Text(),
            nullable=True,
            comment="GeoJSON geometry, lon/lat degrees (circles and arcs as outlines)",
        ),
        sa.Column(
            "geometry_params",
            sa.JSON(),
            nullable=True,
            comment="exact parameters of the geometry (centre, radius_m, bearings, width_m)",
        ),
        sa.Column("centre_lat", sa.Float(), nullable=True, comment="circle centre latitude"),
        sa.Column("centre_lon", sa.Float(), nullable=True, comment="circle centre longitude"),
        sa.Column("radius_m", sa.Float(), nullable=True, comment="circle radius, metres"),
        sa.Column("min_lat", sa.Float(), nullable=True, comment="bounding box south, degrees"),
        sa.Column("min_lon", sa.Float(), nullable=True, comment="bounding box west, degrees"),
        sa.Column("max_lat", sa.Float(), nullable=True, comment="bounding box north, degrees"),
        sa.Column("max_lon", sa.Float(), nullable=True, comment="bounding box east, degrees"),
        sa.Column("lower_value", sa.Float(), nullable=True, comment="lower limit value"),
        sa.Column("lower_unit", sa.String(), nullable=True, comment="lower limit unit"),
        sa.Column(
            "lower_reference",
            sa.String(),
            nullable=True,
            comment="lower limit reference (MSL, AGL, FL, SFC ...)",
        ),
        sa.Column(
            "lower_m",
            sa.Float(),
            nullable=True,
            comment="lower limit in metres above its reference",
        ),
        sa.Column("upper_value", sa.Float(), nullable=True, comment="upper limit value"),
        sa.Column("upper_unit", sa.String(), nullable=True, comment="upper limit unit"),
        sa.Column(
            "upper_reference",
            sa.String(),
            nullable=True,
            comment="upper limit reference (MSL, AGL, FL, UNL ...)",
        ),
        sa.Column(
            "upper_m",
            sa.Float(),
            nullable=True,
            comment="upper limit in metres above its reference (NULL: unlimited)",
        ),
        sa.Column("efflevel", sa.String(), nullable=True, comment="EFFLEVEL as given"),
        sa.Column("remarks", sa.JSON(), nullable=True, comment="remarks / free text"),
        sa.Column(
            "acm_status", sa.String(), nullable=True, comment="ACMSTAT/CMSTAT: ADD, CHANGE, DELETE"
        ),
        sa.Column("datum", sa.String(), nullable=True, comment="GEODATUM of the ACM"),
        sa.ForeignKeyConstraint(
            ["message_id"],
            ["message.id"],
            name=op.f("fk_airspace_message_id_message"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_airspace")),
        comment="ACO airspaces (ACMs): shape, geometry, vertical limits.",
    )
    with op.batch_alter_table("airspace", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_airspace_message_id"), ["message_id"], unique=False)
        batch_op.create_index("ix_airspace_name", ["name"], unique=False)

    op.create_table(
        "message_reference",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("message_id", sa.Integer(), nullable=False, comment="the referring message"),
        sa.Column(
            "seq", sa.Integer(), nullable=False, comment="order of the REF set in the message"
        ),
        sa.Column("serial_letter", sa.String(), nullable=True, comment="REF f1 (A, B ...)"),
        sa.Column(
            "message_type",
            sa.String(),
            nullable=True,
            comment="REF f2 type of the referenced message or document (ACO, DOC ...)",
        ),
        sa.Column("originator", sa.String(), nullable=True, comment="REF f3 originator"),
        sa.Column("dtg", sa.String(), nullable=True, comment="REF f4 date-time as written"),
        sa.Column("serial", sa.String(), nullable=True, comment="REF f5 serial number"),
        sa.Column("special_notation", sa.String(), nullable=True, comment="REF f6"),
        sa.Column("raw", sa.Text(), nullable=False, comment="the REF set as received"),
        sa.Column(
            "referenced_message_id",
            sa.Integer(),
            nullable=True,
            comment="the referenced message when it is in the database",
        ),
        sa.ForeignKeyConstraint(
            ["message_id"],
            ["message.id"],
            name=op.f("fk_message_reference_message_id_message"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["referenced_message_id"],
            ["message.id"],
            name=op.f("fk_message_reference_referenced_message_id_message"),
            ondelete="SET NULL",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_message_reference")),
        comment="REF sets: what a message refers to (an ATO's REF to its ACO).",
    )
    with op.batch_alter_table("message_reference", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_message_reference_message_id"), ["message_id"], unique=False
        )
        batch_op.create_index(
            batch_op.f("ix_message_reference_referenced_message_id"),
            ["referenced_message_id"],
            unique=False,
        )
        batch_op.create_index(
            "ix_message_reference_target", ["message_type", "originator"], unique=False
        )

    op.create_table(
        "tasking_unit",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("message_id", sa.Integer(), nullable=False, comment="owning ATO"),
        sa.Column(
            "seq", sa.Integer(), nullable=False, comment="order of first appearance in the ATO"
        ),
        sa.Column("country", sa.String(), nullable=True, comment="TSKCNTRY f1 country code"),
        sa.Column("service", sa.String(), nullable=True, comment="SVCTASK armed service code"),
        sa.Column("unit", sa.String(), nullable=True, comment="TASKUNIT unit designator"),
        sa.Column("unit_location", sa.String(), nullable=True, comment="TASKUNIT location"),
        sa.Column(
            "task_grouping_category",
            sa.String(),
            nullable=True,
            comment="TSKGRPG f1 task grouping category (UNIT, PACKAGE ...)",
        ),
        sa.Column(
            "task_grouping_value",
            sa.String(),
            nullable=True,
            comment="TSKGRPG f2 task grouping value",
        ),
        sa.ForeignKeyConstraint(
            ["message_id"],
            ["message.id"],
            name=op.f("fk_tasking_unit_message_id_message"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_tasking_unit")),
        comment="Tasking tree nodes of an ATO (country, service, unit).",
    )
    with op.batch_alter_table("tasking_unit", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_tasking_unit_message_id"), ["message_id"], unique=False
        )

    op.create_table(
        "airspace_control_point",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("airspace_id", sa.Integer(), nullable=False, comment="owning airspace"),
        sa.Column("seq", sa.Integer(), nullable=False, comment="order within the airspace"),
        sa.Column(
            "type", sa.String(), nullable=False, comment="control point type (IP, CP, EP ...)"
        ),
        sa.Column("name", sa.String(), nullable=False, comment="control point name"),
        sa.Column("lat", sa.Float(), nullable=True, comment="latitude, degrees"),
        sa.Column("lon", sa.Float(), nullable=True, comment="longitude, degrees"),
        sa.Column("altitude", sa.String(), nullable=True, comment="altitude as given"),
        sa.ForeignKeyConstraint(
            ["airspace_id"],
            ["airspace.id"],
            name=op.f("fk_airspace_control_point_airspace_id_airspace"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_airspace_control_point")),
        comment="Control points (CNTRLPT) of airspaces.",
    )
    with op.batch_alter_table("airspace_control_point", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_airspace_control_point_airspace_id"), ["airspace_id"], unique=False
        )

    op.create_table(
        "airspace_period",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("airspace_id", sa.Integer(), nullable=False, comment="owning airspace"),
        sa.Column("seq", sa.Integer(), nullable=False, comment="order within the airspace"),
        sa.Column("start", sa.DateTime(timezone=True), nullable=False, comment="start (UTC)"),
        sa.Column(
            "end", sa.DateTime(timezone=True), nullable=True, comment="end (UTC; NULL: open)"
        ),
        sa.Column("mode", sa.String(), nullable=False, comment="DISCRETE or INTERVAL"),
        sa.Column("interval", sa.String(), nullable=True, comment="INTERVAL frequency word"),
        sa.Column("duration", sa.String(), nullable=True, comment="INTERVAL duration text"),
        sa.Column(
            "stop_qualifier",
            sa.String(),
            nullable=True,
            comment="stop qualifier as given (UFN, NLT ...)",
        ),
        sa.Column("extra", sa.JSON(), nullable=True, comment="other period fields"),
        sa.ForeignKeyConstraint(
            ["airspace_id"],
            ["airspace.id"],
            name=op.f("fk_airspace_period_airspace_id_airspace"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_airspace_period")),
        comment="Activation periods of airspaces.",
    )
    with op.batch_alter_table("airspace_period", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_airspace_period_airspace_id"), ["airspace_id"], unique=False
        )
        batch_op.create_index("ix_airspace_period_window", ["start", "end"], unique=False)

    op.create_table(
        "mission",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("message_id", sa.Integer(), nullable=False, comment="owning message"),
        sa.Column("unit_id", sa.Integer(), nullable=True, comment="tasked unit"),
        sa.Column(
            "seq", sa.Integer(), nullable=False, comment="order of the mission in its message"
        ),
        sa.Column("mission_number", sa.String(), nullable=False, comment="AMSNDAT mission number"),
        sa.Column(
            "amc_mission_number",
            sa.String(),
            nullable=True,
            comment="AMSNDAT AMC mission / event number",
        ),
        sa.Column("package_id", sa.String(), nullable=True, comment="AMSNDAT package id"),
        sa.Column(
            "mission_commander", sa.String(), nullable=True, comment="AMSNDAT mission commander"
        ),
        sa.Column(
            "primary_mission_type",
            sa.String(),
            nullable=True,
            comment="AMSNDAT primary mission type (CAS, RECCE ...)",
        ),
        sa.Column(
            "secondary_mission_type",
            sa.String(),
            nullable=True,
            comment="AMSNDAT secondary mission type",
        ),
        sa.Column("alert_status", sa.String(), nullable=True, comment="AMSNDAT alert status"),
        sa.Column(
            "residual_indicator",
            sa.String(),
            nullable=True,
            comment="AMSNDAT residual mission indicator (F, N, R)",
        ),
        sa.Column("comao_id", sa.String(), nullable=True, comment="AMSNDAT COMAO identifier"),
        sa.Column("mission_role", sa.String(), nullable=True, comment="AMSNDAT mission role"),
        sa.Column("departure_name", sa.String(), nullable=True, comment="DEPLOC value"),
        sa.Column(
            "departure_kind",
            sa.String(),
            nullable=True,
            comment="DEPLOC kind (ICAO, NAME, POSITION)",
        ),
        sa.Column("departure_lat", sa.Float(), nullable=True, comment="DEPLOC latitude, deg"),
        sa.Column("departure_lon", sa.Float(), nullable=True, comment="DEPLOC longitude, deg"),
        sa.Column(
            "departure_time",
            sa.DateTime(timezone=True),
            nullable=True,
            comment="departure time (UTC)",
        ),
        sa.Column("recovery_name", sa.String(), nullable=True, comment="ARRLOC value"),
        sa.Column(
            "recovery_kind",
            sa.String(),
            nullable=True,
            comment="ARRLOC kind (ICAO, NAME, POSITION)",
        ),
        sa.Column("recovery_lat", sa.Float(), nullable=True, comment="ARRLOC latitude, deg"),
        sa.Column("recovery_lon", sa.Float(), nullable=True, comment="ARRLOC longitude, deg"),
        sa.Column(
            "recovery_time",
            sa.DateTime(timezone=True),
            nullable=True,
            comment="recovery time (UTC)",
        ),
        sa.Column("remarks", sa.JSON(), nullable=True, comment="AMPN / NARR text of the mission"),
        sa.Column(
            "classification",
            sa.JSON(),
            nullable=True,
            comment="classification of the mission when it differs from the message's",
        ),
        sa.ForeignKeyConstraint(
            ["message_id"],
            ["message.id"],
            name=op.f("fk_mission_message_id_message"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["unit_id"],
            ["tasking_unit.id"],
            name=op.f("fk_mission_unit_id_tasking_unit"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_mission")),
        comment="Aircraft missions of an ATO / AIRTASK (AMSNDAT and what follows it).",
    )
    with op.batch_alter_table("mission", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_mission_message_id"), ["message_id"], unique=False)
        batch_op.create_index("ix_mission_mission_number", ["mission_number"], unique=False)
        batch_op.create_index(batch_op.f("ix_mission_unit_id"), ["unit_id"], unique=False)

    op.create_table(
        "mission_aircraft",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("mission_id", sa.Integer(), nullable=False, comment="owning mission"),
        sa.Column("seq", sa.Integer(), nullable=False, comment="order within the mission"),
        sa.Column("count", sa.Integer(), nullable=False, comment="MSNACFT f1 number of aircraft"),
        sa.Column("type", sa.String(), nullable=False, comment="ACTYP: code or OTHAC: text"),
        sa.Column("type_descriptor", sa.String(), nullable=False, comment="ACTYP or OTHAC"),
        sa.Column("callsign", sa.String(), nullable=True, comment="MSNACFT call sign"),
        sa.Column(
            "primary_config", sa.String(), nullable=True, comment="primary configuration code"
        ),
        sa.Column(
            "secondary_config", sa.String(), nullable=True, comment="secondary configuration code"
        ),
        sa.Column("iff_mode1", sa.String(), nullable=True, comment="IFF/SIF mode 1 code"),
        sa.Column("iff_mode2", sa.String(), nullable=True, comment="IFF/SIF mode 2 code"),
        sa.Column("iff_mode3", sa.String(), nullable=True, comment="IFF/SIF mode 3/A code"),
        sa.Column("iff_mode4", sa.String(), nullable=True, comment="IFF mode 4 as given"),
        sa.Column("iff_mode5", sa.String(), nullable=True, comment="IFF mode 5 as given"),
        sa.Column(
            "datalink",
            sa.JSON(),
            nullable=True,
            comment="Link 16 call sign, TACAN channel, JU address ... as given",
        ),
        sa.ForeignKeyConstraint(
            ["mission_id"],
            ["mission.id"],
            name=op.f("fk_mission_aircraft_mission_id_mission"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_mission_aircraft")),
        comment="MSNACFT sets of a mission.",
    )
    with op.batch_alter_table("mission_aircraft", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_mission_aircraft_mission_id"), ["mission_id"], unique=False
        )

    op.create_table(
        "mission_location",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("mission_id", sa.Integer(), nullable=False, comment="owning mission"),
        sa.Column("seq", sa.Integer(), nullable=False, comment="order within the mission"),
        sa.Column("kind", sa.String(), nullable=True, comment="location type (ORBIT ...)"),
        sa.Column("name", sa.String(), nullable=True, comment="mission location name"),
        sa.Column("start", sa.DateTime(timezone=True), nullable=True, comment="start time (UTC)"),
        sa.Column("stop", sa.DateTime(timezone=True), nullable=True, comment="stop time (UTC)"),
        sa.Column("altitude_ft", sa.Float(), nullable=True, comment="altitude, feet MSL"),
        sa.Column(
            "upper_altitude_ft",
            sa.Float(),
            nullable=True,
            comment="upper altitude of a block, feet MSL",
        ),
        sa.Column("priority", sa.Integer(), nullable=True, comment="mission priority"),
        sa.Column("radius_m", sa.Float(), nullable=True, comment="area radius, metres"),
        sa.Column(
            "points",
            sa.Text(),
            nullable=True,
            comment="the points as a GeoJSON MultiPoint (lon, lat degrees, in order)",
        ),
        sa.ForeignKeyConstraint(
            ["mission_id"],
            ["mission.id"],
            name=op.f("fk_mission_location_mission_id_mission"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_mission_location")),
        comment="AMSNLOC sets of a mission.",
    )
    with op.batch_alter_table("mission_location", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_mission_location_mission_id"), ["mission_id"], unique=False
        )

    op.create_table(
        "mission_route_point",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("mission_id", sa.Integer(), nullable=False, comment="owning mission"),
        sa.Column("seq", sa.Integer(), nullable=False, comment="order along the route"),
        sa.Column("name", sa.String(), nullable=True, comment="point name or ICAO code"),
        sa.Column("kind", sa.String(), nullable=True, comment="ICAO, NAME or POSITION"),
        sa.Column("lat", sa.Float(), nullable=True, comment="latitude, degrees"),
        sa.Column("lon", sa.Float(), nullable=True, comment="longitude, degrees"),
        sa.Column("time", sa.DateTime(timezone=True), nullable=True, comment="time there (UTC)"),
        sa.Column("altitude_ft", sa.Float(), nullable=True, comment="altitude, feet"),
        sa.ForeignKeyConstraint(
            ["mission_id"],
            ["mission.id"],
            name=op.f("fk_mission_route_point_mission_id_mission"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_mission_route_point")),
        comment="Route points of a mission.",
    )
    with op.batch_alter_table("mission_route_point", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_mission_route_point_mission_id"), ["mission_id"], unique=False
        )

    op.create_table(
        "mission_target",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("mission_id", sa.Integer(), nullable=False, comment="owning mission"),
        sa.Column("seq", sa.Integer(), nullable=False, comment="order within the mission"),
        sa.Column("designator", sa.String(), nullable=True, comment="P primary / A alternate"),
        sa.Column("name", sa.String(), nullable=True, comment="target name"),
        sa.Column("target_id", sa.String(), nullable=True, comment="ID: target identifier"),
        sa.Column("category", sa.String(), nullable=True, comment="NONSHIP: category etc."),
        sa.Column("tot", sa.DateTime(timezone=True), nullable=True, comment="time on target (UTC)"),
        sa.Column(
            "net", sa.DateTime(timezone=True), nullable=True, comment="not earlier than (UTC)"
        ),
        sa.Column("nlt", sa.DateTime(timezone=True), nullable=True, comment="not later than (UTC)"),
        sa.Column("dmpi_id", sa.String(), nullable=True, comment="DMPI identifier"),
        sa.Column("dmpi_description", sa.String(), nullable=True, comment="DMPI text"),
        sa.Column("dmpi_lat", sa.Float(), nullable=True, comment="DMPI latitude, degrees"),
        sa.Column("dmpi_lon", sa.Float(), nullable=True, comment="DMPI longitude, degrees"),
        sa.Column("datum", sa.String(), nullable=True, comment="geodetic datum as given"),
        sa.Column("elevation_ft", sa.Float(), nullable=True, comment="target elevation, feet"),
        sa.Column("priority", sa.Integer(), nullable=True, comment="target priority"),
        sa.Column("objective", sa.String(), nullable=True, comment="objective (DESTROY ...)"),
        sa.ForeignKeyConstraint(
            ["mission_id"],
            ["mission.id"],
            name=op.f("fk_mission_target_mission_id_mission"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_mission_target")),
        comment="GTGTLOC sets of a mission.",
    )
    with op.batch_alter_table("mission_target", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_mission_target_mission_id"), ["mission_id"], unique=False
        )

    op.create_table(
        "raw_set",
        sa.Column("id", sa.Integer(), nullable=False, comment="database id"),
        sa.Column("message_id", sa.Integer(), nullable=False, comment="owning message"),
        sa.Column("mission_id", sa.Integer(), nullable=True, comment="owning mission"),
        sa.Column("airspace_id", sa.Integer(), nullable=True, comment="owning airspace"),
        sa.Column("seq", sa.Integer(), nullable=False, comment="order within its owner"),
        sa.Column("set_id", sa.String(), nullable=False, comment="set identifier (AMSNDAT, ...)"),
        sa.Column("fields", sa.JSON(), nullable=False, comment="the set's fields as text"),
        sa.Column("text", sa.Text(), nullable=False, comment="the set as received"),
        sa.Column("line", sa.Integer(), nullable=True, comment="1-based source line of the set"),
        sa.ForeignKeyConstraint(
            ["airspace_id"],
            ["airspace.id"],
            name=op.f("fk_raw_set_airspace_id_airspace"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["message_id"],
            ["message.id"],
            name=op.f("fk_raw_set_message_id_message"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["mission_id"],
            ["mission.id"],
            name=op.f("fk_raw_set_mission_id_mission"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_raw_set")),
        comment="Sets kept verbatim (every set of a mission, for example).",
    )
    with op.batch_alter_table("raw_set", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_raw_set_airspace_id"), ["airspace_id"], unique=False)
        batch_op.create_index(batch_op.f("ix_raw_set_message_id"), ["message_id"], unique=False)
        batch_op.create_index(batch_op.f("ix_raw_set_mission_id"), ["mission_id"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("raw_set", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_raw_set_mission_id"))
        batch_op.drop_index(batch_op.f("ix_raw_set_message_id"))
        batch_op.drop_index(batch_op.f("ix_raw_set_airspace_id"))

    op.drop_table("raw_set")
    with op.batch_alter_table("mission_target", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_mission_target_mission_id"))

    op.drop_table("mission_target")
    with op.batch_alter_table("mission_route_point", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_mission_route_point_mission_id"))

    op.drop_table("mission_route_point")
    with op.batch_alter_table("mission_location", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_mission_location_mission_id"))

    op.drop_table("mission_location")
    with op.batch_alter_table("mission_aircraft", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_mission_aircraft_mission_id"))

    op.drop_table("mission_aircraft")
    with op.batch_alter_table("mission", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_mission_unit_id"))
        batch_op.drop_index("ix_mission_mission_number")
        batch_op.drop_index(batch_op.f("ix_mission_message_id"))

    op.drop_table("mission")
    with op.batch_alter_table("airspace_period", schema=None) as batch_op:
        batch_op.drop_index("ix_airspace_period_window")
        batch_op.drop_index(batch_op.f("ix_airspace_period_airspace_id"))

    op.drop_table("airspace_period")
    with op.batch_alter_table("airspace_control_point", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_airspace_control_point_airspace_id"))

    op.drop_table("airspace_control_point")
    with op.batch_alter_table("tasking_unit", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_tasking_unit_message_id"))

    op.drop_table("tasking_unit")
    with op.batch_alter_table("message_reference", schema=None) as batch_op:
        batch_op.drop_index("ix_message_reference_target")
        batch_op.drop_index(batch_op.f("ix_message_reference_referenced_message_id"))
        batch_op.drop_index(batch_op.f("ix_message_reference_message_id"))

    op.drop_table("message_reference")
    with op.batch_alter_table("airspace", schema=None) as batch_op:
        batch_op.drop_index("ix_airspace_name")
        batch_op.drop_index(batch_op.f("ix_airspace_message_id"))

    op.drop_table("airspace")
    with op.batch_alter_table("message_rejection", schema=None) as batch_op:
        batch_op.drop_index("ix_message_rejection_sha256")

    op.drop_table("message_rejection")
    with op.batch_alter_table("message", schema=None) as batch_op:
        batch_op.drop_index("ix_message_status")
        batch_op.drop_index("ix_message_key")

    op.drop_table("message")
