"""Generated fast paths for the single-packet codec (used by st0601.py; not public).

A telemetry stream repeats the same packet layout frame after frame: the same tags, in the same
order, with the same lengths. Both directions exploit that:

* encode: for a given tuple of tags, one Python function is generated (and cached) that range-
  checks the values, maps them with inline arithmetic and packs every fixed-length item with a
  single ``struct.Struct.pack``; anything unusual (a non-float, None, a value out of range, an
  exotic type) raises inside it and the caller falls back to the general encoder, which then
  gives the proper :class:`~gateway.errors.EncodeError` or applies the out-of-range policy.
* decode: after a packet was split the slow way, its layout (the sequence of tag/length bytes) is
  compiled into a ``struct.Struct`` plus a generated converter; the next packet of the same size
  is unpacked in one call and accepted when its tag/length bytes equal the layout's.

Results are identical to the general path (tests/klv/test_st0601_fast.py checks this).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from operator import itemgetter
from typing import Any

import numpy as np

_INT_FMT = {1: "B", 2: "H", 4: "I", 8: "Q"}
_SINT_FMT = {1: "b", 2: "h", 4: "i", 8: "q"}


class Slow(Exception):
    """Raised by generated code: take the general path."""


def _lit(x: float) -> str:
    return repr(float(x))


def build_encoder(
    keys: tuple[Any, ...], env: dict[str, Any], sample: Any = None
) -> Callable[..., bytes] | None:
    """Generate ``f(d, ts, version) -> packet bytes`` for dicts whose keys are exactly ``keys``
    (tags, in order, 1 and 2 excluded). ``env`` carries the codec's tables (from st0601).

    With a ``sample`` dict, the string lengths it has are assumed to recur: when they do (and
    no item needs the general encoder), the whole packet, key to checksum item, is one
    ``struct.pack``; otherwise the pieces are joined."""
    tags = env["TAGS"]
    fam = env["Family"]
    ns: dict[str, Any] = {
        "_Slow": Slow,
        "_L": env["SHORT"],
        "_KEY": env["KEY"],
        "_ber": env["ber_length"],
        "_item": env["encode_item"],
        "_V": tuple(bytes((i,)) for i in range(256)),
        "round": round,
        "_ad": zlib.adler32,
        "len": len,
        "sum": sum,
    }
    if not keys or any(type(k) is not int or k < 1 for k in keys):
        return None
    checks: list[str] = []
    pre: list[str] = []
    segs: list[str] = []  # expressions joined into the packet, after the key and BER length
    sizes: list[str] = []  # their lengths: constants (struct sizes) and len() of the others
    mapped: list[str] = []  # names of the values that go through float arithmetic
    fmt = [">"]
    args: list[str] = []

    def flush() -> None:
        if len(fmt) > 1:
            name = f"_S{len(ns)}"
            ns[name] = st = struct.Struct("".join(fmt))
            segs.append(f"{name}.pack({', '.join(args)})")
            sizes.append(str(st.size))
            fmt[1:] = []
            args.clear()

    fmt.append("2sQ")
    args.extend(["b'\\x02\\x08'", "ts"])
    has65 = 65 in keys
    # the single-struct variant: every piece but the header, strings at the sample's lengths
    allfmt: list[str] = []
    allargs: list[str] = []
    allsize = 10  # the tag 2 item
    guards: list[str] = []
    single = True

    def add(piece: str, *exprs: str) -> None:
        nonlocal allsize
        fmt.append(piece)
        args.extend(exprs)
        allfmt.append(piece)
        allargs.extend(exprs)
        allsize += struct.calcsize(">" + piece)

    for i, tag in enumerate(keys):
        v = f"v{i}"
        spec = tags.get(tag)
        if spec is None:
            flush()
            pre.append(f"x{i} = _item({tag}, {v})")
            segs.append(f"x{i}")
            sizes.append(f"len(x{i})")
            single = False
            continue
        f = spec.family
        pname = f"_P{tag}"
        fl = spec.fixed_len
        if fl:
            ns[pname] = env["PREFIX"][tag]
        if f is fam.UMAP:
            # no explicit range check: below lo the code word is negative, above hi (by more
            # than half a step) it overflows the field -- struct.error either way -> Slow
            k = ((1 << (8 * fl)) - 1) / (spec.hi - spec.lo)
            expr = (
                f"round({v} * {k!r})" if spec.lo == 0 else f"round(({v} - {_lit(spec.lo)}) * {k!r})"
            )
            add(f"{len(ns[pname])}s{_INT_FMT[fl]}", pname, expr)
            mapped.append(v)
        elif f is fam.SMAP:
            # above +hi the code word overflows (struct.error); below -hi it could land on the
            # error indicator, so the lower bound is checked
            checks.append(f"{v} >= {_lit(-spec.hi)}")
            k = ((1 << (8 * fl - 1)) - 1) / spec.hi
            add(f"{len(ns[pname])}s{_SINT_FMT[fl]}", pname, f"round({v} * {k!r})")
            mapped.append(v)
        elif fl in _INT_FMT and f in (fam.UINT, fam.ENUM, fam.FLAGS, fam.TIME):
            pre.append(f"if type({v}) is bool or {v}.__class__ is float: raise _Slow")
            add(f"{len(ns[pname])}s{_INT_FMT[fl]}", pname, v)
        elif fl in _SINT_FMT and f is fam.INT:
            pre.append(f"if type({v}) is bool or {v}.__class__ is float: raise _Slow")
            add(f"{len(ns[pname])}s{_SINT_FMT[fl]}", pname, v)
        elif f is fam.UTF8 and tag < 128:
            flush()
            pre.append(f"s{i} = {v}.encode()")
            pre.append(f"if len(s{i}) > {spec.max_len}: raise _Slow")
            segs.append(f"_T{tag}")
            ns[f"_T{tag}"] = bytes((tag,))
            segs.append(f"_L[len(s{i})]")
            segs.append(f"s{i}")
            sizes.append(f"2 + len(s{i})")
            sv = sample.get(tag) if sample is not None else None
            sl = len(sv.encode()) if isinstance(sv, str) else -1
            if 0 <= sl <= spec.max_len:
                ns[f"_Q{tag}"] = bytes((tag, sl))
                allfmt.append(f"2s{sl}s")
                allargs.extend([f"_Q{tag}", f"s{i}"])
                allsize += 2 + sl
                guards.append(f"len(s{i}) == {sl}")
            else:
                single = False
        else:
            flush()
            pre.append(f"x{i} = _item({tag}, {v})")
            segs.append(f"x{i}")
            sizes.append(f"len(x{i})")
            single = False
    if not has65:
        add("3s", "b'\\x41\\x01' + _V[version]")
    add("2s", "b'\\x01\\x02'")
    flush()
    if single:
        total = allsize + 2  # + the checksum value
        ns["_H"] = env["KEY"] + env["ber_length"](total) + bytes((2, 8))
        ns["_SALL"] = struct.Struct(f">{len(ns['_H'])}sQ" + "".join(allfmt))
    ns["_get"] = itemgetter(*keys)
    # Python floats and ints (and numpy float64, a float) map in double precision exactly like
    # the general path; anything else (numpy float32/float16/ints, Decimal...) goes there
    ns["_OKT"] = frozenset({float, int, np.float64})
    names = ", ".join(f"v{i}" for i in range(len(keys)))
    const = sum(int(x) for x in sizes if x.isdigit()) + 2  # + the checksum value
    var = [x for x in sizes if not x.isdigit()]
    lines = ["def _enc(d, ts, version):"]
    lines.append(f"    {names}{',' if len(keys) == 1 else ''} = _get(d)")
    if mapped:
        lines.append(f"    if not _OKT.issuperset(map(type, ({', '.join(mapped)},))): raise _Slow")
    if checks:
        lines.append(f"    if not ({' and '.join(checks)}): raise _Slow")
    lines.extend("    " + p for p in pre)
    joined = [
        f"n = {' + '.join([str(const), *var])}",
        f"head = b''.join((_KEY, _L[n] if n < 128 else _ber(n), {', '.join(segs)}))",
    ]
    if single:
        packed = f"head = _SALL.pack(_H, ts, {', '.join(allargs)})"
        if guards:
            lines.append(f"    if {' and '.join(guards)}:")
            lines.append(f"        {packed}")
            lines.append("    else:")
            lines.extend("        " + j for j in joined)
        else:
            lines.append(f"    {packed}")
    else:
        lines.extend("    " + j for j in joined)
    lines.append("    if len(head) <= 512:")
    lines.append(
        "        ck = ((_ad(head[0::2]) & 0xFFFF) << 8) + (_ad(head[1::2]) & 0xFFFF) - 257"
    )
    lines.append("    else:")
    lines.append("        ck = (sum(head[0::2]) << 8) + sum(head[1::2])")
    lines.append("    return head + (ck & 0xFFFF).to_bytes(2, 'big')")
    src = "\n".join(lines)
    exec(compile(src, f"<klv-encoder {keys[:6]}...>", "exec"), ns)
    fn: Callable[..., bytes] = ns["_enc"]
    return fn


class Layout:
    """A compiled packet layout: one struct over the body, the tag/length bytes it must show,
    the item table for :class:`~gateway.klv.st0601.Packet`, and a generated value converter."""

    __slots__ = ("body_off", "conv", "index", "items", "prefixes", "st")

    def __init__(
        self,
        st: struct.Struct,
        body_off: int,
        prefixes: tuple[bytes, ...],
        items: list[tuple[int, int, int, int]],
        conv: Callable[[tuple[Any, ...]], dict[int, Any]],
    ) -> None:
        self.st = st
        self.body_off = body_off
        self.prefixes = prefixes
        self.items = items
        self.conv = conv
        self.index: dict[int, tuple[int, int, int, int]] = {}
        for it in items:
            self.index.setdefault(it[0], it)


def build_layout(
    data: bytes, items: list[tuple[int, int, int, int]], env: dict[str, Any]
) -> Layout | None:
    """Compile the layout of a packet that was split without problems."""
    tags = env["TAGS"]
    fam = env["Family"]
    if not items:
        return None
    body_off = 0  # the key and BER length are checked as part of the first item's prefix
    fmt = [">"]
    prefixes: list[bytes] = []
    ns: dict[str, Any] = {"ERROR": env["ERROR"], "_DEC": env["DECODERS"]}
    exprs: list[str] = []
    seen: set[int] = set()
    for j, (tag, toff, voff, n) in enumerate(items):
        start = 0 if j == 0 else toff
        prefixes.append(data[start:voff])
        fmt.append(f"{voff - start}s")
        spec = tags.get(tag)
        f = spec.family if spec is not None else None
        r = f"t[{2 * j + 1}]"
        if (
            spec is not None
            and spec.fixed_len == n
            and n in _INT_FMT
            and f in (fam.UMAP, fam.UINT, fam.TIME, fam.CHECKSUM, fam.ENUM, fam.FLAGS)
        ):
            fmt.append(_INT_FMT[n])
            if f is fam.UMAP:
                span, den = spec.hi - spec.lo, (1 << (8 * n)) - 1
                e = f"{r} * {span!r} / {den}"
                expr = e if spec.lo == 0 else f"{spec.lo!r} + {e}"
            elif f is fam.ENUM:
                ns[f"_E{tag}"] = {int(m): m for m in spec.enum}
                expr = f"_E{tag}.get({r}, {r})"
            elif f is fam.FLAGS:
                ns[f"_F{tag}"] = spec.enum
                expr = f"_F{tag}({r})"
            else:
                expr = r
        elif (
            spec is not None and spec.fixed_len == n and n in _SINT_FMT and f in (fam.SMAP, fam.INT)
        ):
            fmt.append(_SINT_FMT[n])
            if f is fam.SMAP:
                den = (1 << (8 * n - 1)) - 1
                expr = f"(ERROR if {r} == {-(den + 1)} else {r} * {spec.hi!r} / {den})"
            else:
                expr = r
        else:
            fmt.append(f"{n}s")
            if f is fam.UTF8:
                expr = f"{r}.decode()"
            elif tag < len(env["DECODERS"]):
                expr = f"_DEC[{tag}]({r})"
            else:
                expr = r
        if tag not in seen:
            seen.add(tag)
            exprs.append(f"{tag}: {expr}")
    src = "def _conv(t):\n    return {" + ", ".join(exprs) + "}"
    exec(compile(src, "<klv-layout>", "exec"), ns)
    st = struct.Struct("".join(fmt))
    if st.size != len(data) - body_off:
        return None
    return Layout(st, body_off, tuple(prefixes), items, ns["_conv"])


__all__ = ["Layout", "Slow", "build_encoder", "build_layout"]
