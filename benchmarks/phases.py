"""Time by phase of whole captures, from ``rollout_phases``' 1,000-step chunks.

``python -m benchmarks.phases RESULT.json [--plot PNG]`` prints the summary of a stored
``rollout_phases`` result and redraws its plot; the benchmark itself reports the same summary
(``summarize``). A chunk row is [first step, live worlds, worlds in FREE, THRUST, CLOSING, wall s,
world-steps]; rows recorded before the world-steps column (session 11, machine 3) count every live
world for the whole chunk, which overstates only the last chunk, so it is left out there.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

PHASES = ("free", "thrust", "closing")
COLUMNS = ["first step", "live worlds", "free", "thrust", "closing", "wall s", "world-steps"]


def _rows(chunks, steps_per_chunk: int = 1000) -> np.ndarray:
    """The chunks as a float array with the world-steps column, the first chunk left out (on a fresh
    machine before session 11's warmup fix it included the kernel's compile)."""
    c = np.asarray(chunks, dtype=float)
    if c.shape[1] < len(COLUMNS):
        c = np.column_stack([c, c[:, 1] * steps_per_chunk])[:-1]
    return c[1:]


def category(c: np.ndarray) -> np.ndarray:
    """Per chunk: 'tail' where fewer than half the batch's worlds are live, else 'free' or 'thrust'
    where at least 90 % of the live worlds are in that phase, else 'closing' (closing under way, with
    the chunks where some worlds have started closing)."""
    n = c[0, 1] if len(c) else 0
    live = c[:, 1]
    out = np.full(len(c), "closing", dtype=object)
    out[c[:, 2] >= 0.9 * live] = "free"
    out[c[:, 3] >= 0.9 * live] = "thrust"
    out[live < 0.5 * n] = "tail"
    return out


def summarize(chunks, n_knots: int) -> dict[str, tuple[int, float, float]]:
    """{category: (chunks, wall s, knot-steps/s)} over the chunks (``category``)."""
    c = _rows(chunks)
    cat = category(c)
    out = {}
    for key in (*PHASES, "tail"):
        m = cat == key
        if m.any():
            wall = float(c[m, 5].sum())
            out[key] = (int(m.sum()), wall, float(c[m, 6].sum()) * n_knots / wall)
    return out


def partial(chunks) -> tuple[float, float]:
    """(wall s, wall s at the full batch's rate) of the chunks with fewer live worlds than the batch:
    what a run loses to a part-empty card at its end. The full batch's rate per world-step is that of
    the chunks where 90 % of a full batch is closing (the phase the last worlds are in)."""
    c = _rows(chunks)
    full = c[:, 1] == c[0, 1]
    ref = full & (c[:, 4] >= 0.9 * c[:, 1])
    per = float(c[ref, 5].sum() / c[ref, 6].sum())
    return float(c[~full, 5].sum()), float(c[~full, 6].sum()) * per


def plot(chunks, dt: float, n_knots: int, label: str, path: str) -> str:
    """Stepping rate against simulated time, coloured by the phase most live worlds are in, and the
    number of live worlds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = _rows(chunks)
    t, live = c[:, 0] * dt, c[:, 1]
    rate = c[:, 6] * n_knots / c[:, 5]
    phase = np.argmax(c[:, 2:5], axis=1)
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, (name, col) in enumerate((("free flight", "tab:blue"), ("thrust", "tab:orange"),
                                     ("closing", "tab:red"))):
        m = phase == k
        ax.plot(t[m], rate[m], ".", color=col, label=name)
    n = int(c[0, 1]) if len(c) else 0
    ax.set(xlabel="simulated time of the chunk's first step (s)", ylabel="knot-steps / s",
           title=f"warpnet: stepping rate through whole captures ({label}, {n} worlds)")
    ax.set_ylim(bottom=0)
    ax2 = ax.twinx()
    ax2.plot(t, live, "k-", lw=0.8, label="live worlds")
    ax2.set(ylabel="live worlds", ylim=(0, 1.05 * live.max() if len(c) else 1))
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.phases", description=__doc__)
    p.add_argument("result", help="JSON written by python -m benchmarks -k rollout_phases --out ...")
    p.add_argument("--plot", help="redraw the plot into this PNG")
    p.add_argument("--label", default="", help="card and kernel, for the plot's title")
    p.add_argument("--n-knots", type=int, default=529, help="knots per world (529: the reference net)")
    p.add_argument("--dt", type=float, default=1e-4, help="time step, s")
    a = p.parse_args(argv)
    res = json.load(open(a.result))["results"]
    chunks = next(r for r in res if r["metric"].startswith("chunks"))["config"]["chunks"]
    total = 0.0
    for key, (n, wall, rate) in summarize(chunks, a.n_knots).items():
        total += wall
        print(f"{key:8s} {n:4d} chunks {wall:6.2f} s {rate:.2e} knot-steps/s")
    print(f"stepping {total:.2f} s (the first chunk left out)")
    wall, ideal = partial(chunks)
    print(f"chunks with fewer live worlds than the batch: {wall:.2f} s, {ideal:.2f} s at the full "
          "batch's rate")
    if a.plot:
        print("plot", plot(chunks, a.dt, a.n_knots, a.label or "GPU", a.plot))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
