"""Instructions of the fused kernel's step loop by source line (SASS for sm_90; no GPU needed).

``python -m benchmarks.sass_report [--npt 1] [--all] [--min-blocks 2]`` compiles the fused kernel of
the reference net to PTX with line info (Warp's ahead-of-time compiler), assembles it with ``ptxas
-lineinfo`` and disassembles it with ``nvdisasm -gi``; each instruction is attributed to the line of
``kernels/fused.py`` it was inlined into. Prints, per line of the step loop, the instruction count
and the most frequent opcodes, then the loop's total: a static count (each instruction once), which
says where the code is, not how often it runs. Needs ``ptxas`` and ``nvdisasm`` (CUDA toolkit, or
``pip install nvidia-cuda-nvdisasm``); benchmarks/NOTES.md (optimisation log, item 15) used it.
"""

from __future__ import annotations

import argparse
import collections
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from .ptxas_report import _assemble, _ptx


def _nvdisasm() -> str | None:
    found = shutil.which("nvdisasm")
    if found:
        return found
    import site

    for base in site.getsitepackages():
        hits = glob.glob(os.path.join(base, "nvidia", "*", "bin", "nvdisasm"))
        if hits:
            return hits[0]
    return None


def report(npt: int, work: Path, every_line: bool = False, min_blocks: int = 0) -> None:
    import warp as wp

    wp.config.lineinfo = True
    ptx = _ptx(npt, work).read_bytes().replace(b"\0", b"").decode()
    if min_blocks:  # the launch bounds' blocks per SM (the kernel's own: 1)
        ptx = re.sub(r"\.minnctapersm \d+", f".minnctapersm {min_blocks}", ptx)
    text = _assemble(ptx, work, "-lineinfo")
    print(" ".join(re.findall(r"Used \d+ registers|\d+ bytes stack frame", text)))
    sass = subprocess.run([_nvdisasm(), "-gi", "-c", str(work / "k.cubin")], capture_output=True,
                          text=True).stdout
    src_path = Path(__file__).resolve().parent.parent / "kernels" / "fused.py"
    src = src_path.read_text().splitlines()
    lo = next(i for i, line in enumerate(src, 1) if "for k in range(n_steps):" in line)
    hi = next(i for i, line in enumerate(src, 1) if "# write back" in line)
    count, ops = collections.Counter(), collections.defaultdict(collections.Counter)
    chain, pending = [], False
    for line in sass.splitlines():
        if "//##" in line:  # the inlining chain of the next instruction, innermost first
            if not pending:
                chain, pending = [], True
            chain += [(f.split("/")[-1], int(n)) for f, n in re.findall(r'"([^"]+)", line (\d+)', line)]
            continue
        m = re.match(r"\s+/\*[0-9a-f]{4,}\*/\s+(?:@!?U?P[T0-9]\s+)?([A-Z][A-Z0-9_]*)", line)
        if m:
            pending = False
            own = [c for c in chain if c[0] == "fused.py"]
            n = own[-1][1] if own else 0
            if every_line or lo <= n < hi:
                count[n] += 1
                ops[n][m.group(1)] += 1
    for n in sorted(count):
        text = src[n - 1].strip()[:64] if 0 < n <= len(src) else "(no line)"
        top = ", ".join(f"{k} {v}" for k, v in ops[n].most_common(4))
        print(f"{n:4d} {count[n]:5d}  {text:64s}  {top}")
    total = collections.Counter()
    for c in ops.values():
        total.update(c)
    print(f"step loop (lines {lo}-{hi}): {sum(count.values())} instructions, local memory (spills) "
          f"LDL {total['LDL']} STL {total['STL']}, shared LDS {total['LDS']} STS {total['STS']}, "
          f"BAR {total['BAR']}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.sass_report", description=__doc__)
    p.add_argument("--npt", type=int, default=1, help="nodes per thread")
    p.add_argument("--all", action="store_true", help="every line of the kernel, not only the step loop")
    p.add_argument("--min-blocks", type=int, default=0,
                   help="blocks per SM for the launch bounds (ptxas then limits the registers)")
    a = p.parse_args(argv)
    if shutil.which("ptxas") is None or _nvdisasm() is None:
        print("ptxas or nvdisasm not found (CUDA toolkit; pip install nvidia-cuda-nvdisasm)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        report(a.npt, Path(tmp), a.all, a.min_blocks)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
