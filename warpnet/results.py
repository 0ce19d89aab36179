"""Per-scenario results of a batched rollout."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .params import NAMES

__all__ = ["Results", "STATUS_BITS", "status_names"]

STATUS_BITS = {"never_opened": 1, "close_timeout": 2, "diverged": 4}
"""Status bit flags (0 = ok: opened, closed by the plane trigger, finite)."""

SCALARS = ("cqi", "V_n", "S_n", "q_n", "fuel", "t_open", "t_close", "t_end", "locked_pairs", "success",
           "status", "steps")


INTS = ("locked_pairs", "success", "status", "steps")
ARRAYS = ("inputs", *SCALARS, "mu_positions", "snapshots", "final_positions")  # per-world, leading axis n


def status_names(status: int) -> str:
    """'ok' or the '+'-joined names of the set status bits."""
    names = [k for k, b in STATUS_BITS.items() if int(status) & b]
    return "+".join(names) if names else "ok"


@dataclass
class Results:
    """Results of n scenarios, as NumPy arrays with a leading scenario axis.

    CQI and its parts are NaN for diverged worlds (``ok`` is False there); ``t_open`` is NaN for a
    net that never opened. Times in s, fuel in kg, V_n m^3, S_n m^2, q_n m.
    """

    inputs: np.ndarray
    """(n, 18) scenarios in the table's units (controls as used)."""
    cqi: np.ndarray
    V_n: np.ndarray
    S_n: np.ndarray
    q_n: np.ndarray
    fuel: np.ndarray
    t_open: np.ndarray
    t_close: np.ndarray
    t_end: np.ndarray
    locked_pairs: np.ndarray
    success: np.ndarray
    status: np.ndarray
    steps: np.ndarray
    """(n,) integration steps from t = 0 to each world's t_end. Worlds that joined the shared
    trajectory (``meta['prefix_worlds']`` of them at thrust-on, ``meta['trunk_worlds']`` of those past
    it, ``meta['trunk_steps']`` steps in all; ``meta['checkpoint_worlds']`` before it) did not step
    ``meta['shared_steps']`` of them (in all) themselves; the shared world stepped
    ``meta['shared_world_steps']`` in this run (0 when kept from an earlier one)."""
    mu_times: np.ndarray | None = None
    """(T,) recording times, s."""
    mu_positions: np.ndarray | None = None
    """(n, T, 4, 3) MU positions at mu_times (NaN after a world's t_end)."""
    snapshot_times: np.ndarray | None = None
    snapshots: np.ndarray | None = None
    """(n, n_snap, n_nodes, 3) node positions at snapshot_times (knots then MUs; NaN past t_end)."""
    final_positions: np.ndarray | None = None
    """(n, n_nodes, 3) node positions at t_end (when requested)."""
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.cqi)

    @property
    def ok(self) -> np.ndarray:
        """Worlds that did not diverge."""
        return (self.status & STATUS_BITS["diverged"]) == 0

    @property
    def diverged(self) -> np.ndarray:
        return ~self.ok

    def status_text(self) -> list[str]:
        return [status_names(s) for s in self.status]

    def columns(self) -> dict[str, np.ndarray]:
        """Inputs and scalar results as named columns."""
        cols = {n: self.inputs[:, i] for i, n in enumerate(NAMES)}
        for k in SCALARS:
            cols[k] = getattr(self, k)
        return cols

    def summary(self) -> dict:
        """Aggregate figures over the worlds that did not diverge (diverged ones are only counted)."""
        ok = self.ok
        n_ok = int(ok.sum())
        s = {"n": len(self), "n_ok": n_ok, "n_diverged": int((~ok).sum()),
             "n_never_opened": int(((self.status & 1) != 0).sum()),
             "n_close_timeout": int(((self.status & 2) != 0).sum())}
        if n_ok:
            c = self.cqi[ok]
            s.update({
                "success_rate": float(self.success[ok].mean()),
                "cqi_median": float(np.median(c)), "cqi_mean": float(c.mean()),
                "cqi_min": float(c.min()), "cqi_max": float(c.max()),
                "fuel_median_kg": float(np.median(self.fuel[ok])),
                "fuel_mean_kg": float(self.fuel[ok].mean()),
                "locked_pairs_mean": float(self.locked_pairs[ok].mean()),
                "t_close_mean": float(np.nanmean(self.t_close[ok])),
            })
        s.update({k: v for k, v in self.meta.items() if isinstance(v, (int, float, str))})
        return s

    def save_csv(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        cols = self.columns()
        with path.open("w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(["scenario", *cols.keys(), "status_text"])
            text = self.status_text()
            for r in range(len(self)):
                row = [r]
                for k, v in cols.items():
                    x = v[r]
                    row.append(int(x) if k in INTS else f"{float(x):.9g}")
                row.append(text[r])
                wr.writerow(row)
        return path

    def save_summary(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.summary(), indent=2))
        return path

    def take(self, idx) -> Results:
        """The results of scenarios ``idx`` (an index array), in that order."""
        kw = {k: None if getattr(self, k) is None else getattr(self, k)[idx] for k in ARRAYS}
        return Results(**kw, mu_times=self.mu_times, snapshot_times=self.snapshot_times, meta=dict(self.meta))

    @staticmethod
    def concatenate(parts: list[Results]) -> Results:
        """Join results of consecutive chunks (recordings must share their time grids)."""
        if len(parts) == 1:
            return parts[0]

        def cat(name):
            vals = [getattr(p, name) for p in parts]
            return None if vals[0] is None else np.concatenate(vals, axis=0)

        kw = {k: cat(k) for k in ARRAYS}
        return Results(**kw, mu_times=parts[0].mu_times, snapshot_times=parts[0].snapshot_times)
