"""hypothesis strategies built from the DLI message table: in-range engineering values."""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

from gateway.dli_upload.codec import DliMessage
from gateway.dli_upload.table import FieldDef, MessageDef

ASCII = st.characters(min_codepoint=1, max_codepoint=127)


def field_values(f: FieldDef) -> st.SearchStrategy[Any]:
    """Values the encoder must accept for a field."""
    if f.kind == "text":
        return st.text(ASCII, max_size=f.size - 1)
    if f.kind == "float":
        return st.floats(width=32, allow_nan=False, allow_infinity=False)
    if f.kind in ("scaled", "bam", "time"):
        assert f.min is not None and f.max is not None
        return st.floats(min_value=f.min, max_value=f.max, allow_nan=False)
    assert f.raw_min is not None and f.raw_max is not None
    if f.allowed is not None:
        return st.one_of(*(st.integers(a, b) for a, b in f.allowed))
    if f.bitmask is not None:
        mask = f.bitmask
        return st.integers(0, mask).map(lambda r: r & mask)
    return st.integers(f.raw_min, f.raw_max)


def message_values(m: MessageDef) -> st.SearchStrategy[dict[str, Any]]:
    """A random subset of a message's fields with in-range values."""
    return st.fixed_dictionaries({}, optional={f.key: field_values(f) for f in m.fields})


def dli_messages(defs: list[MessageDef]) -> st.SearchStrategy[DliMessage]:
    def build(m: MessageDef) -> st.SearchStrategy[DliMessage]:
        return st.builds(
            DliMessage,
            st.just(m.type),
            message_values(m),
            ack_requested=st.booleans(),
            source_id=st.integers(0, 0xFFFFFFFF),
            dest_id=st.integers(0, 0xFFFFFFFF),
            sequence=st.integers(0, 0xFFFF),
            version=st.integers(0, 127),
            checksum=st.sampled_from([0, 2, 4]),
        )

    return st.sampled_from(defs).flatmap(build)
