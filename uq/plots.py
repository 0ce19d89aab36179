"""PNG plots of UQ results (matplotlib's Agg canvas; no pyplot state, safe in scripts and servers)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .estimators import PRIMARY, SobolResult
from .montecarlo import MCResult
from .perturbation import PerturbationResult

__all__ = ["plot_sobol", "plot_scatter", "plot_perturbation_vs_mc"]


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


def plot_sobol(result: SobolResult, path: str | Path, *, outputs: Sequence[str] | None = None,
               first: str = PRIMARY[0], total: str = PRIMARY[1], clipped: bool = False) -> Path:
    """Bar chart of S_i and S_Ti per input with bootstrap-interval error bars, one panel per output.

    Args:
        result: the indices.
        path: PNG file to write.
        outputs: which outputs (default all).
        first, total: which estimators to show.
        clipped: show the clipped view (negative estimates at 0) instead of the raw values.
    """
    outputs = list(outputs or result.outputs)
    p = len(result.inputs)
    # fixed margins (inches): a constrained layout would double the drawing time
    W, row, top, bottom = max(5.0, 0.55 * p + 2), 2.8, 0.3, 0.9 if p > 6 else 0.4
    H = row * len(outputs)
    fig = Figure(figsize=(W, H))
    fig.subplots_adjust(left=0.8 / W, right=1 - 0.15 / W, top=1 - top / H, bottom=bottom / H,
                        hspace=(top + bottom) / (row - top - bottom))
    axes = fig.subplots(len(outputs), 1, squeeze=False)[:, 0]
    x = np.arange(p)
    w = 0.38
    for ax, name in zip(axes, outputs, strict=True):
        o = result.outputs[name]
        view = o.clipped() if clipped else {"first": o.first, "total": o.total}
        for k, (kind, est, off, lab) in enumerate((("first", first, -w / 2, "$S_i$"),
                                                    ("total", total, w / 2, "$S_{Ti}$"))):
            val = view[kind][est]
            cis = o.first_ci if kind == "first" else o.total_ci
            yerr = None
            if cis is not None:
                ci = cis[est]
                lo = np.maximum(ci[:, 0], 0) if clipped else ci[:, 0]
                yerr = np.stack([np.maximum(val - lo, 0), np.maximum(ci[:, 1] - val, 0)])
            ax.bar(x + off, val, w, yerr=yerr, capsize=2, label=f"{lab} ({est})", color=f"C{k}")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(x, result.inputs, rotation=45 if p > 6 else 0, ha="right" if p > 6 else "center")
        conf = result.analysis.get("conf_level")
        ax.set_title(f"{name}: M = {o.M}" + (f" ({o.n_excluded} blocks excluded)" if o.n_excluded else "")
                     + (f", {conf:.0%} bootstrap CI" if o.first_ci is not None else "")
                     + (" (clipped)" if clipped else ""), fontsize=9, y=1.0)  # y: no title layout pass
        ax.set_ylabel("index")
    axes[0].legend(fontsize=8)  # one legend: the same two series in every panel
    return _save(fig, path)


def plot_scatter(X: np.ndarray, names: Sequence[str], outputs: Mapping[str, np.ndarray], path: str | Path, *,
                 output: str | None = None, max_points: int = 4000, seed: int = 0) -> Path:
    """Scatter of one output against each input (a random subset of at most ``max_points`` rows).

    Args:
        X: ``(n, p)`` inputs, columns ``names``.
        names: input names.
        outputs: output name -> ``(n,)``.
        path: PNG file to write.
        output: which output (default the first).
    """
    X = np.asarray(X, float)
    output = output or next(iter(outputs))
    y = np.asarray(outputs[output], float)
    rows = np.flatnonzero(np.isfinite(y))
    if len(rows) > max_points:
        rows = np.sort(np.random.default_rng(seed).choice(rows, max_points, replace=False))
    p = len(names)
    ncol = min(p, 6)
    nrow = -(-p // ncol)
    # fixed margins and plain markers: a third of the time of a constrained layout of scatter collections
    w, h = 2.4 * ncol, 2.1 * nrow
    fig = Figure(figsize=(w, h))
    fig.subplots_adjust(left=0.55 / w, right=1 - 0.1 / w, bottom=0.45 / h, top=1 - 0.12 / h, wspace=0.3,
                        hspace=0.45 * 2.1 / 1.6)
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    for j, ax in enumerate(axes):
        if j >= p:
            ax.set_axis_off()
            continue
        ax.plot(X[rows, j], y[rows], ".", ms=2.2, alpha=0.4, mew=0)
        ax.set_xlabel(names[j], fontsize=8)
        if j % ncol == 0:
            ax.set_ylabel(output, fontsize=8)
        ax.tick_params(labelsize=7)
    return _save(fig, path)


def plot_perturbation_vs_mc(pert: PerturbationResult, mc: MCResult, path: str | Path, *,
                            outputs: Sequence[str] | None = None,
                            mc_data: Mapping[str, np.ndarray] | None = None) -> Path:
    """Monte Carlo histogram (density) of each output with the perturbation method's normal
    ``N(y(x0), sum (g_i sigma_i)^2)`` over it, and both means marked."""
    outputs = [k for k in (outputs or pert.mean) if k in mc.outputs]
    data = mc_data if mc_data is not None else mc.data
    fig = Figure(figsize=(4.2 * len(outputs), 3.2), layout="constrained")
    axes = fig.subplots(1, len(outputs), squeeze=False)[0]
    for ax, name in zip(axes, outputs, strict=True):
        o = mc.outputs[name]
        if data is not None and name in data:
            v = np.asarray(data[name], float)
            ax.hist(v[np.isfinite(v)], bins=o.hist_edges, density=True, alpha=0.5,
                    label=f"Monte Carlo (n={o.n_used})")
        else:
            widths = np.diff(o.hist_edges)
            ax.bar(o.hist_edges[:-1], o.hist_counts / (o.hist_counts.sum() * widths), widths, align="edge",
                   alpha=0.5, label=f"Monte Carlo (n={o.n_used})")
        mu, sd = pert.mean[name], pert.std(name)
        lo = min(o.hist_edges[0], mu - 4 * sd)
        hi = max(o.hist_edges[-1], mu + 4 * sd)
        t = np.linspace(lo, hi, 400)
        if sd > 0:
            ax.plot(t, np.exp(-0.5 * ((t - mu) / sd) ** 2) / (sd * np.sqrt(2 * np.pi)), "C1",
                    label=f"perturbation ({pert.scheme}, {pert.n_runs} runs)")
        ax.axvline(o.mean, color="C0", ls="--", lw=1)
        ax.axvline(mu, color="C1", ls=":", lw=1)
        ax.set_title(f"{name}: MC {o.mean:.3g} +- {o.std:.2g}, pert. {mu:.3g} +- {sd:.2g}", fontsize=8)
        ax.set_xlabel(name)
        ax.legend(fontsize=7)
    return _save(fig, path)
