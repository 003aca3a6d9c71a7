"""The DLI message database: the table's definitions and the one compiled codec of each.

:class:`MessageDatabase` is the only owner of codecs: it builds one
:class:`~gateway.dli_upload.compiled.MessageCodec` per definition when it is built and binds it
to the definition (``MessageDef.codec``), so ``defn.encode(values)``, ``db.codec(type)`` and
the datagram functions of :mod:`gateway.dli_upload.codec` all use the same compiled functions.
The packaged table is loaded once per process (:func:`load_database` without a path).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from functools import cache
from pathlib import Path
from typing import Any

from gateway.errors import ValidationError

from .compiled import MessageCodec
from .table import MessageDef, load_table


class MessageDatabase:
    """All message definitions, indexed by message type and by name, with their codecs."""

    def __init__(self, messages: list[MessageDef], *, meta: Mapping[str, Any] | None = None):
        self.meta: dict[str, Any] = dict(meta or {})
        self._by_type: dict[int, MessageDef] = {}
        self._by_name: dict[str, MessageDef] = {}
        for m in messages:
            if m.type in self._by_type:
                raise ValidationError(f"message type {m.type} defined twice", field=m.type)
            if m.codec is not None:
                raise ValidationError(
                    f"{m.title} already belongs to another MessageDatabase", field=m.type
                )
            self._by_type[m.type] = m
            for alias in (m.name.lower(), m.key):
                self._by_name[alias] = m
        #: message type -> its compiled codec (read-only for everyone else)
        self.codecs: Mapping[int, MessageCodec] = {
            t: MessageCodec(m) for t, m in self._by_type.items()
        }
        for t, m in self._by_type.items():
            m.codec = self.codecs[t]
        #: the same codecs by their Message Type as on the wire (2 bytes, big-endian), for
        #: the datagram decoder
        self.wire_codecs: Mapping[bytes, MessageCodec] = {
            t.to_bytes(2, "big"): c for t, c in self.codecs.items()
        }

    def by_type(self, msg_type: int) -> MessageDef:
        """The definition of a message number (KeyError if the table has none)."""
        return self._by_type[msg_type]

    def codec(self, msg_type: int) -> MessageCodec:
        """The compiled codec of a message number (KeyError if the table has none)."""
        return self.codecs[msg_type]

    def get(self, msg_type: int) -> MessageDef | None:
        return self._by_type.get(msg_type)

    def by_name(self, name: str) -> MessageDef:
        """By printed name (case-insensitive) or snake_case key."""
        return self._by_name[name.strip().lower()]

    def __contains__(self, msg_type: object) -> bool:
        return msg_type in self._by_type

    def __iter__(self) -> Iterator[MessageDef]:
        return iter(sorted(self._by_type.values(), key=lambda m: m.type))

    def __len__(self) -> int:
        return len(self._by_type)

    @property
    def types(self) -> list[int]:
        return sorted(self._by_type)


def load_database(path: str | Path | None = None) -> MessageDatabase:
    """The message table as a :class:`MessageDatabase` (the packaged table by default).

    The default table is loaded and compiled once per process and shared.
    """
    if path is None:
        return default_database()
    msgs, meta = load_table(path)
    return MessageDatabase(msgs, meta=meta)


@cache
def default_database() -> MessageDatabase:
    """The packaged table's database (built on first use, then shared)."""
    msgs, meta = load_table(None)
    return MessageDatabase(msgs, meta=meta)


__all__ = ["MessageDatabase", "default_database", "load_database"]
