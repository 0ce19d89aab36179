"""Convex hulls of finished worlds in worker processes, while the device steps the others.

A capture is scored by the convex hull of its net (``qoi.hulls``: Qhull through SciPy). Qhull holds
the interpreter lock, so on a GPU one host thread computed the hulls of all worlds one after the
other, and the hulls of the last worlds to finish were left for after the last step (0.34-0.54 s of a
2,500-capture run on an H100: benchmarks/NOTES.md item 41). :class:`HullPool` sends groups of
worlds to worker processes (started with ``python -c``, so that a user's script is never imported
again; they load ``warpnet/qoi.py`` alone, without Warp), each computing ``qoi.hulls`` on its own
core: the same function on the same float64 points, so the same volumes and areas bit for bit. A
worker that fails takes its jobs' futures with it; ``Batch.results`` then computes those hulls here.
"""

from __future__ import annotations

import atexit
import contextlib
import itertools
import os
import pickle
import subprocess
import sys
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

__all__ = ["HullPool", "HullThread", "shared", "workers_for"]

MIN_CORES = 6  # below this (a CPU-only or CI machine) the hulls are computed by one host thread


def workers_for() -> int:
    """Hull workers on this machine: the environment's WARPNET_HULL_WORKERS if set (0: none), else a
    core each, leaving two to the process driving the device, at most 8; 0 below MIN_CORES cores."""
    if os.environ.get("WARPNET_HULL_WORKERS"):
        return max(0, int(os.environ["WARPNET_HULL_WORKERS"]))
    cores = os.cpu_count() or 1
    return 0 if cores < MIN_CORES else min(8, cores - 2)


_shared: HullPool | None | bool = False  # False: not started yet
_shared_lock = threading.Lock()


def shared() -> HullPool | None:
    """This process's hull workers (``workers_for()`` of them), started on first use and shared by
    every simulator; None where there are none."""
    global _shared
    with _shared_lock:
        if _shared is False:
            n = workers_for()
            pool = HullPool(n) if n else None
            _shared = pool if pool is not None and len(pool) else None
            if _shared is not None:
                atexit.register(_shared.close)
        return _shared


class HullPool:
    """``workers`` processes computing ``qoi.hulls`` of (n, k, 3) point sets: ``submit(points)``
    returns a Future of (volume, area), (n,) each. Jobs go to the worker with the fewest pending."""

    def __init__(self, workers: int):
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        self._workers: list[_Worker] = []
        for _ in range(workers):
            try:
                self._workers.append(_Worker(env))
            except OSError:
                break
        self._ids = itertools.count()

    def __len__(self) -> int:
        return len(self._workers)

    def submit(self, points: np.ndarray) -> Future:
        live = [w for w in self._workers if w.alive]
        if not live:
            f: Future = Future()
            f.set_exception(RuntimeError("no hull worker is running"))
            return f
        return min(live, key=lambda w: w.pending).submit(next(self._ids), np.ascontiguousarray(points))

    def map(self, points: np.ndarray) -> list[tuple[slice, Future]]:
        """``points`` split into one job per live worker: [(rows, future)]."""
        n, k = len(points), max(1, sum(w.alive for w in self._workers))
        cuts = np.linspace(0, n, min(n, k) + 1).astype(int)
        return [(slice(a, b), self.submit(points[a:b])) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]

    def close(self) -> None:
        workers, self._workers = self._workers, []
        for w in workers:
            w.close()

    def __del__(self):
        with contextlib.suppress(Exception):
            self.close()


class HullThread:
    """One host thread computing ``qoi.hulls`` (where there are no hull workers), with HullPool's
    ``map`` and ``close``."""

    def __init__(self):
        self._ex = ThreadPoolExecutor(max_workers=1)

    def map(self, points: np.ndarray) -> list[tuple[slice, Future]]:
        from .qoi import hulls

        return [(slice(None), self._ex.submit(hulls, points, 1))]

    def close(self) -> None:
        self._ex.shutdown(wait=True, cancel_futures=True)


class _Worker:
    """One worker process and the thread that reads its answers."""

    def __init__(self, env):
        self.proc = subprocess.Popen([sys.executable, "-c", _WORKER, _QOI, __file__], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env)
        self.futures: dict[int, Future] = {}
        self.lock = threading.Lock()
        self.alive = True
        threading.Thread(target=self._read, daemon=True).start()

    @property
    def pending(self) -> int:
        return len(self.futures)

    def submit(self, job: int, points: np.ndarray) -> Future:
        f: Future = Future()
        with self.lock:
            if not self.alive:
                f.set_exception(RuntimeError(f"hull worker exited with {self.proc.poll()}"))
                return f
            self.futures[job] = f
            try:
                pickle.dump((job, points), self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                self.proc.stdin.flush()
            except (OSError, ValueError):
                self._fail()
        return f

    def _read(self) -> None:
        try:
            while True:
                job, vol, area = pickle.load(self.proc.stdout)
                with self.lock:
                    f = self.futures.pop(job)
                f.set_result((vol, area))
        except Exception:  # EOF: the worker has exited or died
            with self.lock:
                self._fail()

    def _fail(self) -> None:
        """Under the lock: every pending job fails (``Batch.results`` computes them here)."""
        self.alive = False
        for f in self.futures.values():
            if not f.done():
                f.set_exception(RuntimeError(f"hull worker exited with {self.proc.poll()}"))
        self.futures.clear()

    def close(self) -> None:
        with contextlib.suppress(OSError, ValueError):
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


_QOI = str(Path(__file__).with_name("qoi.py"))
# A worker: at a lower priority than the process driving the device (it starts while that process
# steps), its answers on a copy of its stdout (its stdout proper goes to stderr, so that nothing an
# import prints can mix with them), and only NumPy and SciPy imported: warpnet/qoi.py and this file
# are loaded alone, not the warpnet package (Warp).
_WORKER = """
import importlib.util, os, sys
if hasattr(os, "nice"):
    os.nice(10)
fd = os.dup(1)
os.dup2(2, 1)
def load(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
qoi = load("_warpnet_qoi", sys.argv[1])
load("_warpnet_hullpool", sys.argv[2])._serve(fd, qoi.hulls)
"""


def _serve(fd: int, hulls) -> None:
    """A worker: (job, points) pickles from stdin, ``hulls(points, 1)`` as (job, volume, area) pickles
    to file descriptor fd."""
    inp, out = sys.stdin.buffer, os.fdopen(fd, "wb")
    while True:
        try:
            job, points = pickle.load(inp)
        except EOFError:
            break
        vol, area = hulls(points, 1)
        pickle.dump((job, vol, area), out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()
    os._exit(0)
