"""The registry of vehicle links (``gateway vehicles``, ``/vehicles``): where an upload goes.

A vehicle link is a name for a VSM address (``udp://HOST:PORT``, normalised as consumer
endpoints are) and the DLI IDs an upload uses towards it: the VSM's (``vsm_id``, the Source ID
its messages must carry and the Destination ID of ours) and ours as its CUCS (``cucs_id``);
either may be left to the defaults of the upload client (0x1B000001 and 0x1B200001). An upload
names the link (``POST /uploads`` ``vehicle``, ``gateway upload --vehicle``), so an operator
chooses from what an admin registered instead of typing an address; the job's parameters and
its audit record name the link and its address as they were when the upload was accepted.

Links are never edited: a changed address is another link (or this one removed and added
again), so a name in an older record keeps the meaning it had. Removing a link disables it by
default (it stays on record and no upload goes to it; the name cannot be registered again);
``delete`` removes the row. Every change is audited (``vehicle.added``, ``vehicle.disabled``,
``vehicle.deleted``).
"""

from __future__ import annotations

import re
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from gateway.app import audit
from gateway.app.service_lists import link_json
from gateway.app.service_lists import list_links as list_links  # the listing, without the ORM
from gateway.app.users import _check_name, normalise_endpoint
from gateway.errors import StoreError, ValidationError
from gateway.store.base import StoreSession
from gateway.store.service import VehicleLinkRow

#: the largest DLI ID (32 bits); 0xFFFFFFFF is the broadcast ID, no vehicle's own
MAX_DLI_ID = 0xFFFFFFFF
#: the rule of a look-up of a link that is not registered (HTTP 404)
NOT_REGISTERED = "vehicle link registered"
#: at most this many characters of description
MAX_DESCRIPTION = 500
#: a VSM address as a whole (full-string match: no options, paths or trailing characters)
_ADDRESS = re.compile(
    r"udp://(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?):\d{1,5}\Z"
)


def check_address(text: Any, *, field: str = "vsm") -> str:
    """``udp://HOST:PORT`` exactly (port 1..65535; host lower-cased, the port without leading
    zeros): the form links are stored and compared in."""
    if not isinstance(text, str) or not _ADDRESS.match(text):
        raise ValidationError(
            f"bad VSM address {text!r}",
            field=field,
            rule="udp://HOST:PORT (port 1..65535), nothing else",
            got=text,
        )
    return normalise_endpoint(text, field=field)


class UploadTargetRefused(ValidationError):
    """An upload to an address this caller may not send to (HTTP 403): an unregistered one,
    from anyone but an admin giving a test-range reason."""

    http_status = 403


def parse_dli_id(value: Any, *, field: str) -> int | None:
    """A DLI ID: None, an integer, or a text in decimal or ``0x`` hex; 0 .. 0xFFFFFFFE (the
    broadcast ID 0xFFFFFFFF is refused: a link names one vehicle)."""
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    if isinstance(value, bool):
        n = None
    elif isinstance(value, int):
        n = value
    elif isinstance(value, str):
        try:
            n = int(value.strip(), 0)
        except ValueError:
            n = None
    else:
        n = None
    if n is None or not 0 <= n < MAX_DLI_ID:
        raise ValidationError(
            f"bad {field} {value!r}",
            field=field,
            rule="a DLI ID: 0 .. 0xFFFFFFFE, decimal or 0x hex (0xFFFFFFFF is the broadcast ID)",
            got=value,
        )
    return n


def _check_description(text: str | None) -> str | None:
    if text is None:
        return None
    text = text.strip()
    if len(text) > MAX_DESCRIPTION or any(ord(ch) < 32 for ch in text):
        raise ValidationError(
            "bad description",
            field="description",
            rule=f"at most {MAX_DESCRIPTION} characters, one line, no control characters",
            got=text[:80],
        )
    return text or None


def add_link(
    engine: Engine,
    name: str,
    vsm: str,
    *,
    vsm_id: Any = None,
    cucs_id: Any = None,
    description: str | None = None,
    by: str = "system",
) -> dict[str, Any]:
    """Register link ``name`` to the VSM at ``vsm`` (audited ``vehicle.added``); a name
    registered before, even disabled, is refused (409)."""
    _check_name(name, "vehicle link")
    address = check_address(vsm)
    vid = parse_dli_id(vsm_id, field="vsm_id")
    cid = parse_dli_id(cucs_id, field="cucs_id")
    text = _check_description(description)
    try:
        with StoreSession(engine) as s, s.begin():
            r = VehicleLinkRow(
                name=name,
                vsm=address,
                vsm_id=vid,
                cucs_id=cid,
                description=text,
                enabled=True,
                created_at=datetime.now(UTC),
                created_by=by,
            )
            s.add(r)
            s.flush()
            audit.append_in(
                s,
                by,
                "vehicle.added",
                target=f"vehicle:{name}",
                details={"vsm": address, "vsm_id": vid, "cucs_id": cid, "description": text},
            )
            return link_json(r)
    except IntegrityError:
        raise StoreError(
            f"vehicle link {name!r} exists (a removed link keeps its name: pick another)",
            field="name",
            rule="vehicle link names are unique",
            got=name,
        ) from None


def _require(s: Session, name: str) -> VehicleLinkRow:
    r = s.scalar(select(VehicleLinkRow).where(VehicleLinkRow.name == name))
    if r is None:
        raise StoreError(
            f"no vehicle link {name!r} (gateway vehicles list)",
            field="vehicle",
            rule=NOT_REGISTERED,
            got=name,
        )
    return r


def get_link(engine: Engine, name: str) -> dict[str, Any]:
    """Link ``name`` (404 when it is not registered)."""
    with StoreSession(engine) as s:
        return link_json(_require(s, name))


def usable_link(engine: Engine, name: str) -> dict[str, Any]:
    """Link ``name`` for an upload: registered (404 else) and enabled (409 else)."""
    d = get_link(engine, name)
    if not d["enabled"]:
        raise StoreError(
            f"vehicle link {name!r} is disabled (by {d['disabled_by']}): no upload goes to it",
            field="status",
            rule="an upload goes to an enabled vehicle link",
            got=name,
        )
    return d


def disable_link(engine: Engine, name: str, *, by: str = "system") -> dict[str, Any]:
    """Disable link ``name``: no upload goes to it from now on (a queued one is refused when
    it starts); it stays on record. Audited ``vehicle.disabled``; disabling a disabled link
    changes nothing and records nothing."""
    with StoreSession(engine) as s, s.begin():
        r = _require(s, name)
        if r.enabled:
            r.enabled = False
            r.disabled_at = datetime.now(UTC)
            r.disabled_by = by
            s.flush()
            audit.append_in(
                s, by, "vehicle.disabled", target=f"vehicle:{name}", details={"vsm": r.vsm}
            )
        return link_json(r)


def delete_link(engine: Engine, name: str, *, by: str = "system") -> dict[str, Any]:
    """Delete link ``name`` (its row; the jobs and audit records that named it keep the name
    and address). Audited ``vehicle.deleted``."""
    with StoreSession(engine) as s, s.begin():
        r = _require(s, name)
        d = link_json(r)
        s.delete(r)
        s.flush()
        audit.append_in(
            s,
            by,
            "vehicle.deleted",
            target=f"vehicle:{name}",
            details={"vsm": r.vsm, "was_enabled": d["enabled"]},
        )
        return d | {"deleted": True}


def upload_params(link: dict[str, Any]) -> dict[str, Any]:
    """What an upload job keeps of the link it goes to: its name, address and DLI IDs as they
    were when the upload was accepted."""
    return {
        "vehicle": link["name"],
        "vsm": link["vsm"],
        "vsm_id": link["vsm_id"],
        "cucs_id": link["cucs_id"],
    }


def check_still_usable(engine: Engine, params: dict[str, Any]) -> None:
    """At the start of an upload job: the link it was accepted for is still registered,
    enabled and at the same address (an admin may have disabled it meanwhile)."""
    name = params.get("vehicle")
    if not name:
        return
    d = usable_link(engine, str(name))
    if d["vsm"] != params.get("vsm"):  # deleted and registered again elsewhere
        raise ValidationError(
            f"vehicle link {name!r} is now at {d['vsm']}, not {params.get('vsm')}",
            field="vehicle",
            rule="an upload goes where it was accepted for",
        )
