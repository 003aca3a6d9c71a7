"""What every formatted message carries, whatever its format: identification and markings."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from datetime import datetime

from .classification import Classification


class Qualifier(enum.StrEnum):
    """MSGID message qualifier (ADatP-3): what the message does to earlier ones."""

    INI = "INI"  # initial
    CHG = "CHG"  # change
    UPD = "UPD"  # update
    AMP = "AMP"  # amplification
    COR = "COR"  # correction (MSGCORRCANX)
    CAN = "CAN"  # cancel (MSGCORRCANX)


@dataclass(slots=True, kw_only=True)
class MessageReference:
    """A REF set: what this message refers to (another message, a document...)."""

    serial_letter: str | None = None  # REF f1 (A, B, ...)
    message_type: str | None = None  # e.g. ACO, ATO, DOC
    originator: str | None = None
    dtg: str | None = None  # as written (the referenced message's date-time group)
    serial: str | None = None  # referenced message serial number, if given
    special_notation: str | None = None
    raw: str = ""  # the set as received


@dataclass(slots=True, kw_only=True)
class MessageHeader:
    """MSGID and the sets around it: who sent which message, as what."""

    identifier: str  # MSGID f1: ATO, ACO, ACMREQ, MISREP ...
    originator: str  # MSGID f2
    serial: str | None = None  # MSGID f3 message serial number
    month: str | None = None  # MSGID f4 month name (JAN ... DEC)
    qualifier: Qualifier | None = None  # MSGID f5
    qualifier_serial: int | None = None  # MSGID f6 serial number of the qualifier
    exercise: str | None = None  # EXER f1 exercise nickname
    operation: str | None = None  # OPER f1 operation codeword
    classification: Classification | None = None
    acknowledge: bool = False  # AKNLDG/YES
    references: list[MessageReference] = field(default_factory=list)
    period_start: datetime | None = None  # TIMEFRAM/PERIOD FROM
    period_end: datetime | None = None
    as_of: datetime | None = None  # TIMEFRAM ASOF

    @property
    def key(self) -> tuple[str, str, str | None]:
        """The identity a message keeps across its amendments: identifier, originator, serial."""
        return (self.identifier, self.originator, self.serial)
