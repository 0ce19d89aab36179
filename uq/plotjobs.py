"""A study's plots, drawn by worker processes where the machine has cores to spare.

A study starts its workers (:class:`PlotJobs`) before it evaluates its rows: each worker imports
matplotlib on a core of its own while the device steps, then waits for its share of the plots. At the
end the plots are drawn in parallel instead of one after the other, and the process driving the
device never shares its interpreter lock with a matplotlib import. Without spare cores (fewer than
``MIN_CORES``), or if a worker cannot start or fails, the plots are drawn in this process.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import subprocess
import sys
import threading
import warnings
from pathlib import Path

__all__ = ["PlotJobs", "workers_for"]

MIN_CORES = 6  # below this (a CPU-only or CI machine) the cores step worlds; plots are drawn inline


def workers_for(n_plots: int) -> int:
    """Workers for ``n_plots`` plots: one each, leaving two cores to the study, on machines with at
    least MIN_CORES cores; else 0 (inline)."""
    cores = os.cpu_count() or 1
    return 0 if cores < MIN_CORES else max(0, min(n_plots, cores - 2))


class PlotJobs:
    """Plot calls ``(name, args, path, kwargs)`` of :mod:`uq.plots` (``name(*args, path=path,
    **kwargs)``), drawn by ``workers`` processes started now (0: inline, matplotlib imported on a
    thread meanwhile). Use as a context manager: workers left unused are stopped on exit."""

    def __init__(self, workers: int):
        self._procs: list[subprocess.Popen] = []
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        for _ in range(workers):
            try:
                self._procs.append(subprocess.Popen(
                    [sys.executable, "-c", "import uq.plotjobs as j; j._serve()"], stdin=subprocess.PIPE,
                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env))
            except OSError:
                break
        if not self._procs:
            threading.Thread(target=lambda: __import__("uq.plots"), daemon=True).start()

    def draw(self, jobs: list[tuple[str, tuple, Path, dict]]) -> list[Path]:
        """Draw ``jobs``; returns their paths. A worker's failure is warned about and its plots are
        drawn here."""
        procs, self._procs = self._procs, []
        parts = [jobs[i::len(procs)] for i in range(len(procs))]
        failed = [] if procs else list(jobs)
        for p, part in zip(procs, parts, strict=True):
            try:
                p.stdin.write(pickle.dumps(part))
                p.stdin.close()
            except OSError:  # the worker has died: its exit status says so below
                with contextlib.suppress(OSError):
                    p.stdin.close()
        for p, part in zip(procs, parts, strict=True):
            err = p.stderr.read()
            p.stderr.close()
            if p.wait() != 0:
                warnings.warn(f"a plot worker failed (exit {p.returncode}); drawing its plots here: "
                              f"{err.decode(errors='replace')[-500:]}", RuntimeWarning, stacklevel=2)
                failed += part
        for job in failed:
            _call(job)
        return [Path(job[2]) for job in jobs]

    def close(self) -> None:
        """Stop the workers that were not used."""
        procs, self._procs = self._procs, []
        for p in procs:
            p.kill()
            p.wait()
            for f in (p.stdin, p.stderr):
                f.close()

    def __enter__(self) -> PlotJobs:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _call(job) -> Path:
    from . import plots

    name, args, path, kwargs = job
    return getattr(plots, name)(*args, path=path, **kwargs)


def _serve() -> None:
    """A worker: import matplotlib now, then draw the jobs that arrive on stdin (one pickled list)."""
    from . import plots  # noqa: F401  (the import the worker is started early for)

    for job in pickle.load(sys.stdin.buffer):
        _call(job)
    sys.stderr.flush()
    os._exit(0)  # the PNGs are closed: skip the shutdown (`python -m benchmarks -k plot_workers` times it)
