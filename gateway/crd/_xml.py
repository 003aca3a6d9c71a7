"""Hostile-input XML parsing for CRD files.

A CRD file comes from outside (another UCS, a C2 node, a planner's disk), so it is parsed as
hostile input:

* no DTD at all: any ``<!DOCTYPE`` or ``<!ENTITY`` declaration is refused outright by
  :func:`check_safe`, before the parser sees a byte (billion laughs, external entities / XXE);
* the lxml parser itself runs with ``resolve_entities=False, no_network=True, load_dtd=False,
  dtd_validation=False, huge_tree=False`` as a second line of defence;
* a size limit (bytes), a depth limit (element nesting) and an element-count limit, all in
  :class:`Limits`, raise :class:`gateway.errors.LimitError`.

Errors carry the source, line and column (or byte offset) of the fault.
"""

from __future__ import annotations

import codecs
import io
import re
from dataclasses import dataclass

from lxml import etree

from gateway.errors import LimitError, ParseError


@dataclass(frozen=True, slots=True)
class Limits:
    """Limits for one XML document. The defaults suit plans of tens of thousands of waypoints."""

    max_bytes: int = 64 * 1024 * 1024
    max_depth: int = 64
    max_elements: int = 4_000_000


DEFAULT_LIMITS = Limits()

_FORBIDDEN = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_FORBIDDEN_TEXT = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_BOMS = (
    (codecs.BOM_UTF32_LE, "utf-32-le"),
    (codecs.BOM_UTF32_BE, "utf-32-be"),
    (codecs.BOM_UTF16_LE, "utf-16-le"),
    (codecs.BOM_UTF16_BE, "utf-16-be"),
)


def _as_bytes(xml: str | bytes) -> bytes:
    if isinstance(xml, str):
        # lxml refuses str input with an encoding declaration; re-encode as UTF-8 and let
        # the declaration (if any) be replaced.
        text = xml.lstrip("\ufeff")
        if text.startswith("<?xml"):
            end = text.find("?>")
            if end != -1:
                text = text[end + 2 :]
        return text.encode("utf-8")
    return bytes(xml)


def _line_col(data: bytes, offset: int) -> tuple[int, int]:
    line = data.count(b"\n", 0, offset) + 1
    start = data.rfind(b"\n", 0, offset) + 1
    return line, offset - start + 1


def check_safe(
    xml: str | bytes, *, source: str | None = None, limits: Limits = DEFAULT_LIMITS
) -> bytes:
    """Refuse, before any parsing, input over the size limit or holding a DTD or entity
    declaration. Returns the input as bytes (UTF-8 for ``str`` input).

    Raises :class:`LimitError` (size) or :class:`ParseError` (rule ``xml-no-dtd``)."""
    data = _as_bytes(xml)
    if len(data) > limits.max_bytes:
        raise LimitError(
            "XML document is over the size limit",
            source=source,
            offset=limits.max_bytes,
            rule="xml-max-bytes",
            expected=f"<= {limits.max_bytes} bytes",
            got=f"{len(data)} bytes",
        )
    m = _FORBIDDEN.search(data)
    if m is not None:
        line, col = _line_col(data, m.start())
        raise ParseError(
            f"XML {m.group(1).decode().upper()} declarations are refused "
            "(no DTDs or entities: billion-laughs and external-entity defence)",
            source=source,
            line=line,
            column=col,
            offset=m.start(),
            rule="xml-no-dtd",
        )
    # Wide encodings hide the markup from a byte search: decode and look again.
    enc = next((name for bom, name in _BOMS if data.startswith(bom)), None)
    if enc is None and b"\x00" in data[:4]:
        enc = "utf-16-be" if data[:1] == b"\x00" else "utf-16-le"
        if data[:4] in (b"\x00\x00\x00<", b"<\x00\x00\x00"):
            enc = "utf-32-be" if data[:1] == b"\x00" else "utf-32-le"
    if enc is not None:
        try:
            text = data.decode(enc)
        except UnicodeDecodeError as exc:
            raise ParseError(
                f"undecodable {enc} XML: {exc.reason}",
                source=source,
                offset=exc.start,
                rule="xml-encoding",
            ) from None
        mt = _FORBIDDEN_TEXT.search(text)
        if mt is not None:
            raise ParseError(
                f"XML {mt.group(1).upper()} declarations are refused (no DTDs or entities)",
                source=source,
                line=text.count("\n", 0, mt.start()) + 1,
                rule="xml-no-dtd",
            )
    return data


def _parser_kwargs() -> dict[str, bool]:
    return {
        "resolve_entities": False,
        "no_network": True,
        "load_dtd": False,
        "dtd_validation": False,
        "huge_tree": False,
        "remove_comments": True,
        "remove_pis": True,
        "remove_blank_text": True,
    }


def safe_parser() -> etree.XMLParser:
    """An lxml parser with every network, DTD and entity feature off."""
    return etree.XMLParser(**_parser_kwargs())


def parse(
    xml: str | bytes, *, source: str | None = None, limits: Limits = DEFAULT_LIMITS
) -> etree._Element:
    """Parse hostile XML into an lxml element tree, enforcing :class:`Limits`.

    Comments and processing instructions are dropped; whitespace-only text between elements
    is dropped. Raises :class:`ParseError` or :class:`LimitError`; nothing is returned (and
    nothing can be stored) unless every check passed."""
    data = check_safe(xml, source=source, limits=limits)
    depth = 0
    count = 0
    max_depth = limits.max_depth
    max_elements = limits.max_elements
    try:
        ctx = etree.iterparse(io.BytesIO(data), events=("start", "end"), **_parser_kwargs())
        for event, el in ctx:
            if event == "start":
                depth += 1
                count += 1
                if depth > max_depth:
                    raise LimitError(
                        "XML elements nested deeper than the depth limit",
                        source=source,
                        line=el.sourceline,
                        rule="xml-max-depth",
                        expected=f"<= {max_depth}",
                        got=depth,
                    )
                if count > max_elements:
                    raise LimitError(
                        "XML document has more elements than the element limit",
                        source=source,
                        line=el.sourceline,
                        rule="xml-max-elements",
                        expected=f"<= {max_elements}",
                        got=count,
                    )
            else:
                depth -= 1
        root = ctx.root
    except etree.XMLSyntaxError as first:
        exc = first
        try:  # the tree parser reports the first fault more precisely than iterparse
            etree.fromstring(data, safe_parser())
        except etree.XMLSyntaxError as better:
            exc = better
        line, col = exc.position if exc.position else (exc.lineno, None)
        if not line:
            line, col = None, None
        raise ParseError(
            f"malformed XML: {exc.msg}", source=source, line=line, column=col, rule="xml-syntax"
        ) from None
    if root is None:
        raise ParseError("empty XML document", source=source, rule="xml-syntax")
    docinfo = root.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None:  # pragma: no cover - check_safe
        raise ParseError("XML DOCTYPE refused", source=source, rule="xml-no-dtd")
    return root


__all__ = ["DEFAULT_LIMITS", "Limits", "check_safe", "parse", "safe_parser"]
