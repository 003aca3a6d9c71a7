"""Start-up of the commands that open the database (issue 12 §6: <= 0.4 s each).

    .venv/bin/python -m bench.bench_startup                 # best and median of 10 runs
    .venv/bin/python -m bench.bench_startup --repeat 20 --json
    .venv/bin/python -m bench.bench_startup "plan list" "missions list"

Each command runs as ``python -m gateway.cli --db sqlite:///... CMD`` in a subprocess on an
empty, migrated SQLite file (the listings) or on a small populated one (the commands that
show or check one thing: ``examples/demo_ato.txt`` and ``demo_aco.txt`` ingested, plan 1
drafted from mission UA102, submitted and approved, as ``make demo`` does), with the
bytecode cache written by a first run (as an installed
gateway has it), from the tree whose ``gateway`` package this bench imports (so a checkout of
an older commit is measured with its own code). Per command: wall and CPU seconds (the
child's user + system time), best and median, and whether it imported ``sqlalchemy.orm``;
beside them the floors on the same machine: ``import sqlalchemy`` and ``import
sqlalchemy.orm``. The 1-minute load average is printed: wall times on a shared machine count
the waits for a core, so CPU is the figure to compare.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gateway

TARGET_S = 0.4

#: The read-only commands that open the database (they succeed on an empty database).
COMMANDS = (
    "plan list",
    "missions list",
    "airspaces list",
    "db messages",
    "db rejections",
    "users list",
    "consumers list",
    "jobs list",
    "audit list",
    "events list",
    "vehicles list",
)

#: The commands that show or check one thing, timed on the populated database.
POPULATED = (
    "plan show 1",
    "missions show UA102",
    "db current",
    "audit verify",
    "plan check 1",
    "doctor",
)

#: How the populated database is filled: ``gateway`` command lines, run in order.
_FILL = (
    "ingest examples/demo_ato.txt examples/demo_aco.txt",
    "plan from-mission UA102 --place KINS=36.5872,-115.6733 --user planner",
    "plan submit 1 --user planner",
    "plan approve 1 --version 1 --user approver",
)

_ORM_PROBE = (
    "import runpy, sys\n"
    "sys.argv = ['gateway', *sys.argv[1:]]\n"
    "try:\n    runpy.run_module('gateway.cli', run_name='__main__')\n"
    "except SystemExit:\n    pass\n"
    "print('sqlalchemy.orm' in sys.modules, file=sys.stderr)\n"
)


def _run(argv: list[str], env: dict[str, str], cwd: Path) -> None:
    """Run a command; exit status 1 is an answer (``plan check``: blocking conflicts), more
    is a failure."""
    out = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True)
    if out.returncode > 1:
        raise SystemExit(f"{' '.join(argv)}: exit {out.returncode}: {out.stderr.strip()}")


def _child_run(argv: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    _run(argv, env, cwd)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return wall, cpu


def _measure(argv: list[str], env: dict[str, str], cwd: Path, n: int) -> dict[str, float]:
    runs = [_child_run(argv, env, cwd) for _ in range(n)]
    walls, cpus = [r[0] for r in runs], [r[1] for r in runs]
    return {
        "wall_best": round(min(walls), 3),
        "wall_median": round(statistics.median(walls), 3),
        "cpu_best": round(min(cpus), 3),
        "cpu_median": round(statistics.median(cpus), 3),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "commands",
        nargs="*",
        help=f"commands to time (default: the {len(COMMANDS) + len(POPULATED)} known ones)",
    )
    ap.add_argument("--repeat", type=int, default=10, help="runs per command (10)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    commands = args.commands or [*COMMANDS, *POPULATED]

    root = Path(gateway.__file__).resolve().parents[1]
    figs: dict[str, dict[str, object]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = os.environ | {"GATEWAY_HOME": tmp}
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        empty = ["--db", f"sqlite:///{tmp}/b.db"]
        full = ["--db", f"sqlite:///{tmp}/populated.db"]
        if set(commands) & set(POPULATED):
            for line in _FILL:
                fill = [sys.executable, "-m", "gateway.cli", *full, *line.split()]
                subprocess.run(fill, env=env, cwd=root, check=True, capture_output=True)
        for floor in ("sqlalchemy", "sqlalchemy.orm"):
            cmd = [sys.executable, "-c", f"import {floor}"]
            figs[f"import {floor}"] = _measure(cmd, env, root, args.repeat)
        for c in commands:
            db = full if c in POPULATED else empty
            cmd = [sys.executable, "-m", "gateway.cli", *db, *c.split()]
            _run(cmd, env, root)  # warm
            row: dict[str, object] = dict(_measure(cmd, env, root, args.repeat))
            probe = [sys.executable, "-c", _ORM_PROBE, *db, *c.split()]
            out = subprocess.run(probe, env=env, cwd=root, capture_output=True, text=True)
            row["orm"] = out.stderr.strip().splitlines()[-1] == "True"
            row["met"] = row["wall_best"] <= TARGET_S  # type: ignore[operator]
            figs[c] = row
    load = round(os.getloadavg()[0], 2)
    if args.json:
        print(json.dumps({"load_1min": load, "target_s": TARGET_S, "commands": figs}))
        return 0
    print(f"{'command':<22} {'wall best/med':>14} {'CPU best/med':>14}  orm  <= {TARGET_S} s")
    for name, r in figs.items():
        orm = "" if "orm" not in r else ("yes" if r["orm"] else "no")
        met = "" if "met" not in r else ("met" if r["met"] else "not met")
        print(
            f"{name:<22} {r['wall_best']:>6.3f}/{r['wall_median']:<7.3f} "
            f"{r['cpu_best']:>6.3f}/{r['cpu_median']:<7.3f}  {orm:<4} {met}"
        )
    print(f"load average (1 min): {load}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
