"""Schema validation of CRD files with xmlschema (XSD 1.1).

Schemas, shipped as package data in ``gateway/crd/schemas/``:

* ``uas_custom_tags.xsd`` -- the UAS custom-tag schema of Attachment B2-4 (seed L20584-L21660),
  repaired from the OCR by hand; stub types as printed.
* ``crd_core_types.xsd`` -- the project's content for those stubs (``xs:override``).
* ``crd_core.xsd`` -- the project's reconstruction of the core CRD entities (Figure B2-4.1),
  in namespace :data:`gateway.crd._common.NS`; it refers to the custom ``ACTM`` and ``UAV``
  declarations, so validating a CRD file validates its custom part with the repaired schema.

Every problem is a :class:`gateway.errors.ValidationError` with the instance line, the
instance path (``field``), the reason, and the schema file and line of the declaration that
rejected it (``rule``).
"""

from __future__ import annotations

import functools
import re
from importlib import resources
from pathlib import Path
from typing import Any

import xmlschema
from lxml import etree

from gateway.errors import ValidationError

from ._common import NS
from ._xml import DEFAULT_LIMITS, Limits, parse

SCHEMA_FILES = ("crd_core.xsd", "crd_core_types.xsd", "uas_custom_tags.xsd")


def schema_dir() -> Path:
    return Path(str(resources.files("gateway.crd.schemas")))


def schema_path(name: str) -> Path:
    return schema_dir() / name


@functools.cache
def core_schema() -> xmlschema.XMLSchema11:
    """The core reconstruction, with the custom tags (cached; about 0.2 s to build)."""
    return xmlschema.XMLSchema11(str(schema_path("crd_core.xsd")), allow="local", defuse="always")


@functools.cache
def custom_schema() -> xmlschema.XMLSchema11:
    """The repaired UAS custom-tag schema with the project's stub content
    (global elements ``UAS_Custom``, ``ACTM``, ``UAV``)."""
    return xmlschema.XMLSchema11(
        str(schema_path("crd_core_types.xsd")), allow="local", defuse="always"
    )


@functools.cache
def printed_custom_schema() -> xmlschema.XMLSchema10:
    """The repaired custom-tag schema alone, stubs empty as printed (reference only)."""
    return xmlschema.XMLSchema10(
        str(schema_path("uas_custom_tags.xsd")), allow="local", defuse="always"
    )


def _schema_location(validator: Any) -> str | None:
    schema = getattr(validator, "schema", None)
    url = getattr(schema, "url", None) if schema is not None else None
    elem = getattr(validator, "elem", None)
    line = getattr(elem, "sourceline", None) if elem is not None else None
    if url is None:
        return None
    name = Path(str(url)).name
    return f"{name}:{line}" if line else name


_PRED = re.compile(r"\[[^\]]*\]")


def _declaration(schema: Any, path: str | None) -> Any:
    """The XSD element declaration of an instance path (predicates dropped), or None."""
    if not path:
        return None
    try:
        return schema.find(_PRED.sub("", path), namespaces={"crd": NS})
    except Exception:  # pragma: no cover - xmlschema path quirks
        return None


def _convert(err: Any, source: str | None, schema: Any = None) -> ValidationError:
    reason = getattr(err, "reason", None) or str(err)
    elem = getattr(err, "elem", None)
    line = getattr(elem, "sourceline", None) if elem is not None else None
    if line is None:
        line = getattr(err, "sourceline", None)
    path = getattr(err, "path", None)
    decl = _declaration(schema, path) if schema is not None else None
    where = _schema_location(decl) if decl is not None else None
    if where is None:
        where = _schema_location(getattr(err, "validator", None))
    if where is not None and decl is not None and getattr(decl, "name", None):
        local = str(decl.name).rsplit("}", 1)[-1]
        tname = getattr(getattr(decl, "type", None), "name", None)
        tlocal = str(tname).rsplit("}", 1)[-1] if tname else "anonymous type"
        where += f" element {local} ({tlocal})"
    return ValidationError(
        reason,
        source=source,
        line=line,
        field=path,
        rule=f"schema {where}" if where else "schema",
    )


def iter_errors(
    root: etree._Element, *, source: str | None = None, schema: Any = None
) -> list[ValidationError]:
    s = schema or core_schema()
    out = []
    for e in s.iter_errors(etree.ElementTree(root), use_location_hints=False):
        err = _convert(e, source, s)
        _locate_idref(err, root)
        out.append(err)
    return out


_IDREF = re.compile(r"IDREF '([^']*)' not found")


def _locate_idref(err: ValidationError, root: etree._Element) -> None:
    """xmlschema reports an unresolved IDREF at the document root; point at the reference."""
    m = _IDREF.search(err.message)
    if m is None:
        return
    value = m.group(1)
    hits = [
        el
        for el in root.iter()
        if isinstance(el.tag, str) and not len(el) and (el.text or "").strip() == value
    ]
    # IDREFs live in the custom tags (no namespace), e.g. ACTM Tasks/EEI_ID.
    hits.sort(key=lambda el: str(el.tag).startswith("{"))
    if hits:
        err.line = hits[0].sourceline
        err.field = hits[0].getroottree().getpath(hits[0])


def validate_element(root: etree._Element, *, source: str | None = None) -> list[ValidationError]:
    """All schema errors of a parsed CRD document (empty when valid)."""
    return iter_errors(root, source=source)


def validate_string(
    xml: str | bytes, *, source: str | None = None, limits: Limits = DEFAULT_LIMITS
) -> list[ValidationError]:
    """Parse (hostile-input rules) and validate; parse problems raise, schema problems are
    returned."""
    return validate_element(parse(xml, source=source, limits=limits), source=source)


def validate_file(path: str | Path, *, limits: Limits = DEFAULT_LIMITS) -> list[ValidationError]:
    p = Path(path)
    return validate_string(p.read_bytes(), source=str(p), limits=limits)


def validate_custom_parts(
    root: etree._Element, *, source: str | None = None
) -> list[ValidationError]:
    """Validate each UAS custom part of a CRD document (every ``UAV`` and ``UAS_Custom``
    element) on its own against the repaired custom-tag schema. (An ``ACTM`` is checked in
    place by :func:`validate_element`: its ``EEI_ID`` references resolve to the core ``EEI``
    elements of the same document.)"""
    s = custom_schema()
    out: list[ValidationError] = []
    for el in root.iter("UAV", "UAS_Custom"):
        for e in s.iter_errors(el, use_location_hints=False):
            out.append(_convert(e, source, s))
    return out


__all__ = [
    "core_schema",
    "custom_schema",
    "iter_errors",
    "printed_custom_schema",
    "schema_path",
    "validate_custom_parts",
    "validate_element",
    "validate_file",
    "validate_string",
]
