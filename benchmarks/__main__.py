"""Run benchmarks: ``python -m benchmarks [-k FILTER] [--device cpu|cuda] [--repeats N] [--out FILE]``.

Prints one ``name metric value [unit]`` line per result and writes JSON with the machine, card, Warp
version, config and command. ``--list`` shows the registered benchmarks.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from . import cases  # noqa: F401  (registers the benchmarks)
from . import cases_baselines as _cases_baselines  # noqa: F401  (optional JAX baseline)
from .cases_newton import newton_steps  # noqa: F401  (optional Newton baseline)
from .registry import REGISTRY, Recorder


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    p.add_argument("-k", "--filter", default="", help="comma-separated names (substrings) to run, in order")
    p.add_argument("--device", default="cpu", help="cpu or cuda (cuda:0)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="smaller sizes (smoke test of the runner)")
    p.add_argument("--out", type=Path, default=None, help="JSON output (default benchmarks/results/...)")
    p.add_argument("--list", action="store_true")
    a = p.parse_args(argv)
    if a.list:
        for b in REGISTRY.values():
            print(f"{b.name:28s} [{','.join(b.devices)}] {b.doc}")
        return 0
    kind = "cuda" if a.device.startswith("cuda") else "cpu"
    keys = [k for k in a.filter.split(",")] if a.filter else [""]
    todo = []
    for k in keys:
        todo += [b for b in REGISTRY.values() if k in b.name and kind in b.devices and b not in todo]
    if not todo:
        print(f"no benchmark matches {a.filter!r} on {kind}", file=sys.stderr)
        return 2
    rec = Recorder()
    out = a.out or Path(__file__).parent / "results" / f"{kind}_{time.strftime('%Y%m%d_%H%M%S')}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    command = "python -m benchmarks " + " ".join(shlex.quote(x) for x in (argv or sys.argv[1:]))
    for b in todo:
        rec.current = b.name
        t0 = time.perf_counter()
        b.fn(rec, a.device, a.repeats, a.quick)
        print(f"# {b.name} took {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
        rec.dump(out, command)  # after each benchmark: an interrupted run keeps what finished
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
