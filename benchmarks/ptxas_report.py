"""Registers and spills of the fused kernel, as ptxas reports them (no GPU needed).

``python -m benchmarks.ptxas_report [--npt 1 2 3] [--maxnreg 0 128 255]`` compiles the fused kernel
of the reference net to PTX for sm_90 with Warp's ahead-of-time compiler (NVRTC), then assembles it
with the CUDA toolkit's ``ptxas -v`` and prints the registers per thread and the bytes of stack and
spills. ``--maxnreg N`` replaces the kernel's launch bounds by ``.maxnreg N`` (255: how many registers
the kernel would use unconstrained). Needs ``ptxas`` on the PATH; the figures in benchmarks/NOTES.md
(optimisation log, items 5 and 6) come from this script.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


def _ptx(npt: int, out: Path) -> Path:
    import warp as wp

    import warpnet
    from kernels import fused

    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    sim = warpnet.Simulator(device="cpu")
    k = fused.fused_kernel(sim.model.n_nodes, npt, False)
    paths = wp.compile_aot_module(k.module, arch=90, module_dir=str(out / f"npt{npt}"), use_ptx=True)
    return Path(paths[0])


def _assemble(ptx: str, work: Path, *flags: str) -> str:
    """ptxas -v on ``ptx`` (into work/k.cubin, with extra ``flags``); returns ptxas's report."""
    src = work / "k.ptx"
    src.write_text(ptx)
    run = subprocess.run(["ptxas", "-arch=sm_90", "-O3", "-v", *flags, str(src), "-o", str(work / "k.cubin")],
                         capture_output=True, text=True)
    text = run.stdout + run.stderr
    found = re.search(r"Unsupported \.version (\S+); current version is '(\S+)'", text)
    if found:  # NVRTC may be newer than the local ptxas: declare the version ptxas knows
        return _assemble(re.sub(r"^\.version \S+", f".version {found.group(2)}", ptx, flags=re.M), work,
                         *flags)
    return text


def report(npt: int, maxnreg: int, work: Path) -> dict:
    ptx = _ptx(npt, work).read_bytes().replace(b"\0", b"").decode()
    if maxnreg:
        ptx = re.sub(r"\.minnctapersm \d+", f".maxnreg {maxnreg}", ptx)
        ptx = re.sub(r"\.maxntid [\d, ]+", "", ptx)
    text = _assemble(ptx, work)
    regs = re.search(r"Used (\d+) registers", text)
    spill = re.search(r"(\d+) bytes stack frame, (\d+) bytes spill stores, (\d+) bytes spill loads", text)
    if not regs or not spill:
        raise RuntimeError(f"ptxas gave no resource usage:\n{text}")
    return {"npt": npt, "maxnreg": maxnreg or "launch bounds", "registers": int(regs.group(1)),
            "stack_B": int(spill.group(1)), "spill_stores_B": int(spill.group(2)),
            "spill_loads_B": int(spill.group(3))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.ptxas_report", description=__doc__)
    p.add_argument("--npt", type=int, nargs="+", default=[1, 2, 3], help="nodes per thread")
    p.add_argument("--maxnreg", type=int, nargs="+", default=[0], help="0: the kernel's launch bounds")
    a = p.parse_args(argv)
    if shutil.which("ptxas") is None:
        print("ptxas not found (CUDA toolkit): nothing to report", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        for npt in a.npt:
            for r in a.maxnreg:
                print(report(npt, r, Path(tmp)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
