"""Start ``gateway vsm-sim`` as a real separate process on 127.0.0.1 (bounded waits)."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def gateway_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "gateway.cli", *args]


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + os.pathsep + e.get("PYTHONPATH", "")
    return e


@contextlib.contextmanager
def vsm_process(
    *extra: str, timeout: float = 20.0, listen: str = "udp://127.0.0.1:0"
) -> Iterator[tuple[str, subprocess.Popen[str]]]:
    """Yields (``udp://127.0.0.1:PORT``, process); stops the process afterwards."""
    proc = subprocess.Popen(
        gateway_cmd("vsm-sim", "--listen", listen, "--duration", str(timeout), *extra),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env(),
        cwd=ROOT,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().strip()
        assert line.startswith("listening udp://"), line + (
            proc.stderr.read() if proc.stderr else ""
        )
        yield line.split(" ", 1)[1], proc
    finally:
        if proc.poll() is None:
            proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover
            proc.kill()
            proc.wait(timeout=5)
