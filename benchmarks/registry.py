"""A registry of named benchmarks and the machine facts recorded next to every figure."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["Benchmark", "REGISTRY", "benchmark", "batch_sizes", "machine", "Recorder"]


@dataclass
class Benchmark:
    name: str
    fn: Callable
    devices: tuple[str, ...]
    doc: str


REGISTRY: dict[str, Benchmark] = {}


def batch_sizes(default: list[int]) -> list[int]:
    """The batch sizes a benchmark runs: ``BENCH_SIZES`` (comma-separated) if set, else ``default``."""
    env = os.environ.get("BENCH_SIZES")
    return [int(v) for v in env.split(",")] if env else default


def benchmark(name: str, devices=("cpu", "cuda")):
    """Register ``fn(rec, device, repeats)`` under ``name``; it reports through ``rec.add``."""

    def deco(fn):
        REGISTRY[name] = Benchmark(name, fn, tuple(devices), (fn.__doc__ or "").strip().splitlines()[0])
        return fn

    return deco


def machine() -> dict:
    """CPU, GPU (nvidia-smi -L), Warp and Python versions."""
    import warp as wp

    info = {"python": sys.version.split()[0], "platform": platform.platform(), "cpu_count": os.cpu_count(),
            "warp": wp.config.version, "time": time.strftime("%Y-%m-%d %H:%M:%S")}
    try:
        with open("/proc/cpuinfo") as fh:
            info["cpu"] = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), "")
    except OSError:
        pass
    try:
        info["gpus"] = subprocess.run(["nvidia-smi", "-L"], capture_output=True, text=True,
                                      timeout=20).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        info["gpus"] = ""
    return info


@dataclass
class Recorder:
    """Collects results; prints one ``name metric value`` line per result."""

    results: list = field(default_factory=list)
    current: str = ""

    def add(self, metric: str, value, unit: str = "", **config) -> None:
        self.results.append({"name": self.current, "metric": metric, "value": value, "unit": unit,
                             "config": config})
        v = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"{self.current} {metric} {v}" + (f" {unit}" if unit else ""), flush=True)

    def dump(self, path, command: str, extra: dict | None = None) -> None:
        doc = {"machine": machine(), "command": command, "results": self.results, **(extra or {})}
        with open(path, "w") as fh:
            json.dump(doc, fh, indent=2, default=float)
