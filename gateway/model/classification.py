"""Security classification and releasability, format-neutral.

ADatP-3 carries markings in the envelope / AMPN (``CLASSIFICATION:``), CRD in the ACTM metadata
(SecurityClassification, DisseminationControl), KLV in the ST 0102 security set (tag 48). All of
them convert through :class:`Classification`. Levels are ordered so that the highest of several
sources can be taken (:func:`highest`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field


class Level(enum.IntEnum):
    """Classification levels, ordered. NATO and national names map onto the same scale."""

    UNCLASSIFIED = 0
    RESTRICTED = 1
    CONFIDENTIAL = 2
    SECRET = 3
    TOP_SECRET = 4

    @classmethod
    def parse(cls, text: str) -> Level:
        """Read a marking word: ``UNCLAS``, ``NU``, ``NATO SECRET``, ``S``, ``TOP SECRET`` ..."""
        t = " ".join(text.upper().replace("_", " ").split())
        for prefix in ("NATO ", "COSMIC "):
            if t.startswith(prefix):
                t = t[len(prefix) :]
        try:
            return _LEVEL_WORDS[t]
        except KeyError:
            raise ValueError(f"unknown classification marking {text!r}") from None

    @property
    def short(self) -> str:
        return ("U", "R", "C", "S", "TS")[self.value]


_LEVEL_WORDS: dict[str, Level] = {
    "U": Level.UNCLASSIFIED,
    "UNCLAS": Level.UNCLASSIFIED,
    "UNCLASSIFIED": Level.UNCLASSIFIED,
    "NU": Level.UNCLASSIFIED,
    "UNCLASSIFIED//FOUO": Level.UNCLASSIFIED,
    "R": Level.RESTRICTED,
    "RESTRICTED": Level.RESTRICTED,
    "NR": Level.RESTRICTED,
    "C": Level.CONFIDENTIAL,
    "CONFIDENTIAL": Level.CONFIDENTIAL,
    "NC": Level.CONFIDENTIAL,
    "S": Level.SECRET,
    "SECRET": Level.SECRET,
    "NS": Level.SECRET,
    "TS": Level.TOP_SECRET,
    "TOP SECRET": Level.TOP_SECRET,
    "CTS": Level.TOP_SECRET,
}


@dataclass(slots=True, kw_only=True)
class Classification:
    """A classification marking as found, plus its parsed level.

    ``marking`` keeps the source's own words verbatim (nothing is lost); ``releasable_to`` holds
    country or organisation codes (``NATO``, ``USA``, ``GBR``...); ``caveats`` other controls.
    """

    level: Level = Level.UNCLASSIFIED
    marking: str = ""
    releasable_to: list[str] = field(default_factory=list)
    caveats: list[str] = field(default_factory=list)
    system: str | None = None  # e.g. "NATO", "US", from ST 0102 classifying country / ADatP-3

    def dominates(self, other: Classification) -> bool:
        """True when a holder cleared for ``self`` may receive a product marked ``other``."""
        if self.level < other.level:
            return False
        if other.releasable_to:
            mine = set(self.releasable_to)
            return bool(mine & set(other.releasable_to)) or not mine
        return True


UNCLASSIFIED = Classification(level=Level.UNCLASSIFIED, marking="UNCLASSIFIED")


def highest(*items: Classification | None) -> Classification:
    """The classification of a product derived from ``items``: highest level, releasability the
    intersection of the sources' (where any restricts it), caveats the union."""
    present = [c for c in items if c is not None]
    if not present:
        return Classification(level=Level.UNCLASSIFIED, marking="UNCLASSIFIED")
    top = max(present, key=lambda c: c.level)
    rel: set[str] | None = None
    for c in present:
        if c.releasable_to:
            rel = set(c.releasable_to) if rel is None else rel & set(c.releasable_to)
    caveats: list[str] = []
    for c in present:
        for cv in c.caveats:
            if cv not in caveats:
                caveats.append(cv)
    return Classification(
        level=top.level,
        marking=top.marking or top.level.name.replace("_", " "),
        releasable_to=sorted(rel) if rel else [],
        caveats=caveats,
        system=top.system,
    )
