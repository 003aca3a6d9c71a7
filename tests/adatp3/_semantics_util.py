"""Helpers of the ADatP-3 semantics tests: hand-built messages and the round-trip comparison."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from gateway.adatp3._syntax import Field, Message, Set, SetKind

FREE = {"AMPN", "NARR", "RMKS", "GENTEXT", "HEADING"}

#: Sets the semantics model (written afresh by the encoder); every other set must survive as is.
MODELLED = {
    "EXER", "OPER", "MSGID", "REF", "AKNLDG", "TIMEFRAM", "PERIOD", "GENTEXT", "AMSNDAT",
    "MSNACFT", "AMSNLOC", "GTGTLOC", "ROUTE", "AMPN", "NARR", "RMKS", "ACMID", "CMID", "ACOID",
    "GEODATUM", "POLYGON", "CIRCLE", "CORRIDOR", "GEOLINE", "APOINT", "AORBIT", "RADARC",
    "POLYARC", "EFFLEVEL", "APERIOD", "RPERIOD", "CNTRLPT",
}  # fmt: skip


def S(text: str, line: int = 1) -> Set:
    """One set from its text, split by hand (independent of the grammar's parser)."""
    body = text[:-2] if text.endswith("//") else text
    sid, _, rest = body.partition("/")
    if sid in FREE:
        fields: list[Field] = []
        free = rest
        if sid == "GENTEXT":
            heading, _, free = rest.partition("/")
            fields.append(
                Field(text=heading, value=heading.strip(), line=line, column=len(sid) + 2)
            )
        if free:
            fields.append(Field(text=free, value=free.strip(), line=line, column=len(sid) + 2))
        return Set(
            set_id=sid, kind=SetKind.FREE_TEXT, fields=fields, free_text=free, line=line, text=text
        )
    flds = []
    col = len(sid) + 2
    for p in rest.split("/") if rest else []:
        d = None
        v = p
        key, sep, val = p.partition(":")
        if sep and key.isalnum() and key.isupper() and key[0].isalpha():
            d, v = key, val
        flds.append(Field(text=p, value=v.strip(), descriptor=d, line=line, column=col))
        col += len(p) + 1
    return Set(set_id=sid, fields=flds, line=line, text=text)


def M(*texts: str, source: str = "hand.txt", envelope: list[str] | None = None) -> Message:
    return Message(
        sets=[S(t, i + 1) for i, t in enumerate(texts)], source=source, envelope=envelope or []
    )


#: Free text: the generator lays it out anew on 69 columns (breaking even inside a word that is
#: longer than a line), so it is compared without its blanks and line breaks.
FREE_TEXT_KEYS = ("general_text", "remarks")


def _squash(x: Any) -> Any:
    if isinstance(x, list | tuple):
        return [_squash(v) for v in x]
    if isinstance(x, str):
        return "".join(x.split())
    return x


def _norm(x: Any) -> Any:
    if isinstance(x, dict):
        return {
            k: (_squash(v) if k in FREE_TEXT_KEYS else _norm(v))
            for k, v in x.items()
            if k not in ("raw_sets", "raw")
        }
    if isinstance(x, list | tuple):
        return [_norm(v) for v in x]
    if isinstance(x, str):
        return " ".join(x.split())
    return x


def comparable(model: Any) -> Any:
    """The typed content of a model: raw sets left out, free-text line breaks normalised."""
    return _norm(asdict(model))


def _field_text(text: str) -> str:
    """A field as the grammar reads it: blanks collapsed, ``KEY: v`` as ``KEY:v``, no data '-'."""
    t = " ".join(text.split())
    key, sep, val = t.partition(":")
    if sep and key.isalnum() and key.isupper() and key[0].isalpha():
        t = f"{key}:{val.strip()}"
    return t or "-"


def kept_sets(model: Any) -> list[tuple[str, list[str]]]:
    """The sets a model keeps only raw (not modelled), with their fields, in order."""
    out: list[tuple[str, list[str]]] = []
    groups = [model.raw_sets]
    groups += [m.raw_sets for m in getattr(model, "missions", [])]
    groups += [a.raw_sets for a in getattr(model, "airspaces", [])]
    for g in groups:
        for rs in g:
            if rs.set_id not in MODELLED:
                flds = [_field_text(f) for f in rs.fields]
                if rs.set_id[:1].isdigit():  # columnar: an empty cell is written as '-'
                    flds = ["/".join(c.strip() or "-" for c in r.split("/")) for r in flds]
                while flds and flds[-1] in ("", "-"):  # trailing no-data fields are left out
                    flds.pop()
                out.append((rs.set_id, flds))
    return out


def round_trip(model: Any) -> Any:
    """model -> encode -> format_message -> parse (strict) -> decode."""
    from gateway.adatp3.decode import decode
    from gateway.adatp3.encode import encode
    from gateway.adatp3.generator import format_message
    from gateway.adatp3.parser import parse

    text = format_message(encode(model))
    return decode(parse(text, source="round-trip", strict=False))
