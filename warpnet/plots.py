"""Plots of capture results (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["capture_map", "mu_trajectories"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def capture_map(res, path: str | Path) -> Path:
    """Target position (X_D, Y_D) coloured by CQI, success as filled circles; fuel against CQI."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    ok = res.ok
    x, y = res.inputs[:, 0], res.inputs[:, 1]
    c = np.log1p(np.where(ok, res.cqi, np.nan))
    sc = ax[0].scatter(x[ok], y[ok], c=c[ok], cmap="viridis_r", s=40, edgecolors="k", linewidths=0.3)
    fail = ok & ~res.success
    ax[0].scatter(x[fail], y[fail], marker="x", c="r", s=25, label="not captured")
    if (~ok).any():
        ax[0].scatter(x[~ok], y[~ok], marker="s", facecolors="none", edgecolors="m", label="diverged")
    fig.colorbar(sc, ax=ax[0], label="log(1 + CQI)")
    ax[0].set(xlabel="X_D (m)", ylabel="Y_D (m)", title=f"captures: {res.success.sum()} of {len(res)}",
              aspect="equal")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].scatter(res.cqi[ok], res.fuel[ok], c=np.where(res.success[ok], "tab:green", "tab:red"), s=20)
    ax[1].axvline(2.5, color="k", lw=0.8, ls="--")
    ax[1].set(xscale="log", xlabel="CQI", ylabel="fuel (kg)", title="fuel against capture quality")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def mu_trajectories(res, path: str | Path, worlds=None) -> Path:
    """Side view (x-z) and top view (x-y) of the MU paths of a few worlds, with the target."""
    plt = _plt()
    worlds = range(min(4, len(res))) if worlds is None else worlds
    fig, ax = plt.subplots(1, 2, figsize=(11, 5))
    for w in worlds:
        p = res.mu_positions[w]
        for k in range(4):
            lab = f"world {w}" if k == 0 else None
            ax[0].plot(p[:, k, 0], p[:, k, 2], color=f"C{w}", lw=1, label=lab)
            ax[1].plot(p[:, k, 0], p[:, k, 1], color=f"C{w}", lw=1)
        X, Y, Z = res.inputs[w, :3]
        ax[0].plot([X], [Z], "k+", ms=12)
        ax[1].plot([X], [Y], "k+", ms=12)
    ax[0].set(xlabel="x (m)", ylabel="z (m)", title="MU paths, side view (+: target CoM)")
    ax[1].set(xlabel="x (m)", ylabel="y (m)", title="top view", aspect="equal")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
