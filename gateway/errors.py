"""One error tree for the whole gateway.

Every error the gateway raises on bad input derives from :class:`GatewayError` and carries
where the fault is (source, line, column or byte offset), which field, and which rule was
broken, so that a person can act on it and a script can read it (:meth:`GatewayError.to_dict`).

Branches:

* :class:`ParseError`       -- text or bytes that do not follow a grammar (ADatP-3, XML, TS).
* :class:`ValidationError`  -- well-formed input that breaks a rule of a catalogue or schema.
* :class:`EncodeError`      -- a value the gateway was asked to write cannot be written.
* :class:`DecodeError`      -- binary input (DLI, KLV) that cannot be decoded.
* :class:`ProtocolError`    -- a protocol state machine saw something illegal:
  :class:`LocalProtocolError` (we were asked to do something illegal) or
  :class:`RemoteProtocolError` (the peer did).
* :class:`StoreError`       -- the mission database refused an operation.
* :class:`LimitError`       -- input over a configured size, depth or count limit.
"""

from __future__ import annotations

from typing import Any


class GatewayError(Exception):
    """Root of every error the gateway raises on purpose.

    Keyword fields are all optional; ``str(err)`` renders them as
    ``source:line:col: [set/field] message (rule R; expected X, got Y)``.
    """

    def __init__(
        self,
        message: str,
        *,
        source: str | None = None,
        line: int | None = None,
        column: int | None = None,
        offset: int | None = None,
        set_id: str | None = None,
        field: str | int | None = None,
        rule: str | None = None,
        expected: Any = None,
        got: Any = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.source = source
        self.line = line
        self.column = column
        self.offset = offset
        self.set_id = set_id
        self.field = field
        self.rule = rule
        self.expected = expected
        self.got = got

    def location(self) -> str:
        parts: list[str] = []
        if self.source:
            parts.append(str(self.source))
        if self.line is not None:
            parts.append(str(self.line))
            if self.column is not None:
                parts.append(str(self.column))
        elif self.offset is not None:
            parts.append(f"byte {self.offset}")
        return ":".join(parts)

    def __str__(self) -> str:
        loc = self.location()
        where = []
        if self.set_id:
            where.append(str(self.set_id))
        if self.field is not None:
            where.append(f"field {self.field}")
        text = self.message
        if where:
            text = f"[{'/'.join(where)}] {text}"
        extra = []
        if self.rule:
            extra.append(f"rule {self.rule}")
        if self.expected is not None and self.got is not None:
            extra.append(f"expected {self.expected!s}, got {self.got!s}")
        elif self.expected is not None:
            extra.append(f"expected {self.expected!s}")
        elif self.got is not None:
            extra.append(f"got {self.got!s}")
        if extra:
            text = f"{text} ({'; '.join(extra)})"
        return f"{loc}: {text}" if loc else text

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"error": type(self).__name__, "message": self.message}
        for key in ("source", "line", "column", "offset", "set_id", "field", "rule"):
            val = getattr(self, key)
            if val is not None:
                d[key] = val
        if self.expected is not None:
            d["expected"] = str(self.expected)
        if self.got is not None:
            d["got"] = str(self.got)
        return d


class ParseError(GatewayError):
    """Input that does not follow the grammar of its format."""


class ValidationError(GatewayError):
    """Well-formed input that breaks a catalogue, schema or model rule."""


class EncodeError(GatewayError):
    """A value cannot be written in the target format (out of range, bad characters...)."""


class DecodeError(GatewayError):
    """Binary input that cannot be decoded."""


class ProtocolError(GatewayError):
    """A protocol state machine saw something illegal."""


class LocalProtocolError(ProtocolError):
    """We were asked to do something the protocol does not allow in this state."""


class RemoteProtocolError(ProtocolError):
    """The peer sent something the protocol does not allow."""


class StoreError(GatewayError):
    """The mission database refused an operation."""


class LimitError(GatewayError):
    """Input over a configured size, depth or count limit."""


__all__ = [
    "DecodeError",
    "EncodeError",
    "GatewayError",
    "LimitError",
    "LocalProtocolError",
    "ParseError",
    "ProtocolError",
    "RemoteProtocolError",
    "StoreError",
    "ValidationError",
    "format_error",
]


#: Rules of errors about the files a command was given (a missing input, a folder, an output
#: in a missing folder, a file of the wrong kind): the command line exits 2 on them, as on
#: any other usage error, and 1 on errors in the content.
FILE_RULES = frozenset(
    {"input file", "output file", "file exists", "file", "file kind", "file-type"}
)


def format_error(d: dict[str, Any]) -> str:
    """``file:line:col: [set/field] message (rule R)`` for one error or warning object."""
    loc = [str(d[k]) for k in ("source", "line", "column") if d.get(k) is not None]
    if not loc and d.get("offset") is not None:
        loc = [f"byte {d['offset']}"]
    where = "/".join(str(d[k]) for k in ("set_id", "field") if d.get(k) is not None)
    text = str(d.get("message", ""))
    if where:
        text = f"[{where}] {text}"
    extra = []
    if d.get("rule"):
        extra.append(f"rule {d['rule']}")
    if d.get("expected") is not None or d.get("got") is not None:
        extra.append(f"expected {d.get('expected')}, got {d.get('got')}")
    if extra:
        text = f"{text} ({'; '.join(extra)})"
    return f"{':'.join(loc)}: {text}" if loc else text
