"""Run every benchmark module of this folder in turn (each prints its own figures)."""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path


def main() -> int:
    here = Path(__file__).parent
    names = sorted(m.name for m in pkgutil.iter_modules([str(here)]) if m.name.startswith("bench_"))
    status = 0
    for name in names:
        print(f"== bench.{name}", flush=True)
        mod = importlib.import_module(f"bench.{name}")
        rc = mod.main([]) if hasattr(mod, "main") else 0
        status = status or int(rc or 0)
    return status


if __name__ == "__main__":
    sys.exit(main())
