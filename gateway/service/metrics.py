"""Prometheus text-format metrics of one service instance (no client library needed)."""

from __future__ import annotations

import threading
from bisect import bisect_left
from collections import defaultdict

BUCKETS = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0)


class Metrics:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.counters: dict[tuple[str, tuple[tuple[str, str], ...]], float] = defaultdict(float)
        self.hist: dict[tuple[str, str], list[float]] = {}
        self.hist_sum: dict[tuple[str, str], float] = defaultdict(float)
        self.hist_count: dict[tuple[str, str], int] = defaultdict(int)

    def inc(self, name: str, value: float = 1.0, **labels: str) -> None:
        key = (name, tuple(sorted(labels.items())))
        with self._lock:
            self.counters[key] += value

    def observe(self, route: str, method: str, seconds: float) -> None:
        key = (method, route)
        with self._lock:
            b = self.hist.get(key)
            if b is None:
                b = self.hist[key] = [0.0] * (len(BUCKETS) + 1)
            b[bisect_left(BUCKETS, seconds)] += 1
            self.hist_sum[key] += seconds
            self.hist_count[key] += 1

    def value(self, name: str, **labels: str) -> float:
        with self._lock:
            return self.counters.get((name, tuple(sorted(labels.items()))), 0.0)

    def render(self, gauges: dict[str, float] | None = None) -> str:
        out: list[str] = []
        with self._lock:
            names = sorted({k[0] for k in self.counters})
            for n in names:
                out.append(f"# TYPE {n} counter")
                for (name, labels), v in sorted(self.counters.items()):
                    if name == n:
                        out.append(f"{n}{_labels(labels)} {v:g}")
            out.append("# TYPE gateway_http_request_duration_seconds histogram")
            for (method, route), b in sorted(self.hist.items()):
                base = (("method", method), ("route", route))
                acc = 0.0
                for le, c in zip((*BUCKETS, float("inf")), b, strict=True):
                    acc += c
                    lab = _labels((*base, ("le", "+Inf" if le == float("inf") else f"{le:g}")))
                    out.append(f"gateway_http_request_duration_seconds_bucket{lab} {acc:g}")
                out.append(
                    f"gateway_http_request_duration_seconds_sum{_labels(base)} "
                    f"{self.hist_sum[(method, route)]:.6f}"
                )
                out.append(
                    f"gateway_http_request_duration_seconds_count{_labels(base)} "
                    f"{self.hist_count[(method, route)]}"
                )
        for n, v in sorted((gauges or {}).items()):
            out.append(f"# TYPE {n} gauge")
            out.append(f"{n} {v:g}")
        return "\n".join(out) + "\n"


def _esc(v: str) -> str:
    return v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")


def _labels(labels: tuple[tuple[str, str], ...]) -> str:
    if not labels:
        return ""
    return "{" + ",".join(f'{k}="{_esc(str(v))}"' for k, v in labels) + "}"
