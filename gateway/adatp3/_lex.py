"""Line scanner shared by :func:`gateway.adatp3.parser.parse` and ``split_messages``.

The scanner cuts a list of lines into *chunks*: one set (its first and last line), one blank
line, or one stray line (text outside any set that does not start one). It works line by line
with ``str.find``/``str.endswith``; it never loops over characters in Python.

Grammar points it implements (docs/adatp3_grammar.md has the full list):

* a set starts on a line that begins with a set identifier followed by ``/`` (or, for a
  columnar set, a digit-led identifier alone on its line, optionally followed by ``/``);
* a set ends on the first line whose text, trailing blanks removed, ends with ``//``; a ``//``
  inside a line is an empty field, not the end of the set (``REF/B/DOC/X//APR96/-//``);
* a line starting with ``EXER/``, ``OPER/`` or ``MSGID/`` always starts a new set, so a set whose
  ``//`` is missing cannot swallow the next message.
"""

from __future__ import annotations

import re

#: chunk kinds
SET = 0
BLANK = 1
STRAY = 2
SET_OPEN = 3  # a set whose end-of-set marker ``//`` is missing

#: Sets that start a message (USMTF and ADatP-3 order: EXER | OPER, then MSGID).
HEADER_STARTS: tuple[str, ...] = ("EXER/", "OPER/", "MSGID/")

#: Trailer lines of a transmission envelope (ACP 127 "BT" break and "NNNN" end of message).
TRAILER_LINES = frozenset({"BT", "NNNN"})

_SET_ID = re.compile(r"[0-9]{0,3}[A-Z][A-Z0-9.]{0,19}")
_id_cache: dict[str, bool] = {}


def valid_set_id(token: str) -> bool:
    """True when ``token`` has the shape of a set identifier: upper-case letters and digits,
    at least one letter, at most three leading digits (columnar sets: ``5REFUEL``)."""
    ok = _id_cache.get(token)
    if ok is None:
        ok = _SET_ID.fullmatch(token) is not None
        if len(_id_cache) < 4096:
            _id_cache[token] = ok
    return ok


def set_start(line: str) -> str | None:
    """The set identifier that ``line`` starts with, or None when it starts no set."""
    k = line.find("/")
    if k < 0:
        tok = line.strip()
        if tok and tok[0].isdigit() and valid_set_id(tok):
            return tok  # columnar set identifier alone on its line
        return None
    tok = line[:k]
    if tok[:1] in (" ", "\t"):
        tok = tok.strip()
    if tok and valid_set_id(tok):
        return tok
    return None


def ends_set(line: str) -> bool:
    if line.endswith("//"):
        return True
    if line[-1:] in (" ", "\t"):
        return line.rstrip().endswith("//")
    return False


def scan_one(lines: list[str], i: int) -> tuple[int, int, int]:
    """The chunk ``(kind, first_index, last_index)`` that starts at ``lines[i]``."""
    n = len(lines)
    line = lines[i]
    if line.endswith("//") and set_start(line) is not None:
        return (SET, i, i)  # the common case: one set on one line
    if not line or line.isspace():
        return (BLANK, i, i)
    if set_start(line) is None:
        return (STRAY, i, i)
    if ends_set(line):
        return (SET, i, i)
    j = i + 1
    kind = SET_OPEN
    while j < n:
        nxt = lines[j]
        if nxt.startswith(HEADER_STARTS):
            break
        if ends_set(nxt):
            kind = SET
            j += 1
            break
        j += 1
    if kind == SET_OPEN:
        # drop trailing blank lines from an unterminated set
        while j - 1 > i and (not lines[j - 1] or lines[j - 1].isspace()):
            j -= 1
    return (kind, i, j - 1)


def scan(lines: list[str], start: int = 0) -> list[tuple[int, int, int]]:
    """Cut ``lines[start:]`` into chunks ``(kind, first_index, last_index)`` (0-based indexes
    into ``lines``, inclusive)."""
    out: list[tuple[int, int, int]] = []
    n = len(lines)
    i = start
    while i < n:
        chunk = scan_one(lines, i)
        out.append(chunk)
        i = chunk[2] + 1
    return out
