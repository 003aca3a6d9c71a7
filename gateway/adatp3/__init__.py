"""ADatP-3 Build 11 message text format: grammar, catalogue, typed fields, generator.

Public names are re-exported here; implementations live in the modules beside this file.
"""

from ._syntax import Field, Message, Set, SetKind, Warning_
from .parser import parse, split_messages

__all__ = ["Field", "Message", "Set", "SetKind", "Warning_"]
__all__ += ["parse", "split_messages"]
