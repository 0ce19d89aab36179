r"""Sobol' first- and total-order estimators on one Saltelli design, with joint bootstrap intervals.

Notation (the paper's scheme, :class:`uq.SaltelliDesign`): ``y_A``, ``y_B`` the outputs over A and B,
``y_Ci`` over ``C_i`` = B with column i taken from A, so ``y_A, y_Ci`` share only ``x_i`` and
``y_B, y_Ci`` share all inputs but ``x_i``. Means ``<.>`` are over the M rows of a block.

Every output is first centred on its mean over all rows of the design (A, B and every C_i, the
centring SALib applies too) unless ``centre=False``. Estimators (all from the same evaluations):

* ``paper`` (Saltelli 2002 / the Primer, as the paper writes them), ``f0 = <y_A>``,
  ``V = <y_A^2> - f0^2``: ``S_i = (<y_A y_Ci> - f0^2) / V``, ``S_Ti = 1 - (<y_B y_Ci> - f0^2) / V``.
  Without centring the two terms of each difference are ~ mean^2 and cancel catastrophically.
* ``saltelli2010`` (first order): ``S_i = <y_A (y_Ci - y_B)> / V`` with ``V`` the variance (ddof 0)
  of ``[y_A, y_B]``; SALib's ``first_order`` with SALib's A = our B and SALib's ``AB_i`` = our C_i.
* ``jansen`` (total order): ``S_Ti = <(y_B - y_Ci)^2> / (2 V)``; SALib's ``total_order``.
* ``janon`` (Janon et al. 2014), both outputs of a pair for mean and variance: with
  ``m = <(y_A + y_Ci) / 2>``, ``S_i = (<y_A y_Ci> - m^2) / (<(y_A^2 + y_Ci^2) / 2> - m^2)``; the same
  on ``(y_B, y_Ci)`` gives the closed index of the other inputs, and ``S_Ti = 1 -`` that.

All estimators are written through block moments, so the bootstrap (resampling the row index of A, B
and every C_i jointly) is one weighted matrix product per batch of resamples.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .evaluators import Evaluator, Transforms, apply_transforms, evaluate, normalize_outputs
from .results import read_json, to_jsonable, write_json

__all__ = ["FIRST_ESTIMATORS", "TOTAL_ESTIMATORS", "OutputIndices", "SobolResult", "analyze_sobol", "sobol",
           "sobol_moments"]

FIRST_ESTIMATORS = ("paper", "saltelli2010", "janon")
TOTAL_ESTIMATORS = ("paper", "jansen", "janon")
PRIMARY = ("saltelli2010", "jansen")
"""Estimators shown by default (plots, summaries): SALib's pair."""


def _features(yA: np.ndarray, yB: np.ndarray, yC: np.ndarray) -> np.ndarray:
    """Per-row products whose block means give every estimator: ``(M, 5 + 4p)``."""
    return np.concatenate([np.stack([yA, yB, yA * yA, yB * yB, yA * yB], axis=1),
                           yC.T, (yC * yC).T, (yA * yC).T, (yB * yC).T], axis=1)


def _indices(mom: np.ndarray, p: int, centre: bool) -> dict[str, np.ndarray]:
    """Estimates from block moments ``mom (b, 5 + 4p)``: name -> ``(b, p)`` (``S_*`` and ``ST_*``)."""
    mA, mB, mA2, mB2, mAB = (mom[:, j:j + 1] for j in range(5))
    mC, mC2, mAC, mBC = (mom[:, 5 + q * p: 5 + (q + 1) * p] for q in range(4))
    if centre:  # shift by this sample's grand mean (about 0 for the full sample: the data are centred)
        c = (mA + mB + mC.sum(axis=1, keepdims=True)) / (p + 2)
        mA2, mB2, mAB = mA2 - 2 * c * mA + c * c, mB2 - 2 * c * mB + c * c, mAB - c * (mA + mB) + c * c
        mC2, mAC, mBC = mC2 - 2 * c * mC + c * c, mAC - c * (mA + mC) + c * c, mBC - c * (mB + mC) + c * c
        mA, mB, mC = mA - c, mB - c, mC - c
    with np.errstate(divide="ignore", invalid="ignore"):
        f02 = mA * mA
        v_paper = mA2 - f02
        v = 0.5 * (mA2 + mB2) - (0.5 * (mA + mB)) ** 2
        m1 = 0.5 * (mA + mC)
        m2 = 0.5 * (mB + mC)
        out = {
            "S_paper": (mAC - f02) / v_paper,
            "ST_paper": 1.0 - (mBC - f02) / v_paper,
            "S_saltelli2010": (mAC - mAB) / v,
            "ST_jansen": (mB2 - 2 * mBC + mC2) / (2 * v),
            "S_janon": (mAC - m1 * m1) / (0.5 * (mA2 + mC2) - m1 * m1),
            "ST_janon": 1.0 - (mBC - m2 * m2) / (0.5 * (mB2 + mC2) - m2 * m2),
        }
    return out


def sobol_moments(yA: np.ndarray, yB: np.ndarray, yC: np.ndarray, *, centre: bool = True,
                  weights: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Every estimator on one output's blocks (``yA, yB (M,)``, ``yC (p, M)``, all finite).

    Args:
        centre: subtract the grand mean of all rows first (recommended; see the module docstring).
        weights: ``(b, M)`` row multiplicities (bootstrap); default one set of unit weights.

    Returns:
        ``"S_<est>"`` / ``"ST_<est>"`` -> ``(b, p)`` arrays.
    """
    yA, yB, yC = (np.asarray(a, dtype=float) for a in (yA, yB, yC))
    M, p = len(yA), len(yC)
    if centre:
        c = (yA.sum() + yB.sum() + yC.sum()) / (M * (p + 2))
        yA, yB, yC = yA - c, yB - c, yC - c
    F = _features(yA, yB, yC)
    W = np.ones((1, M)) if weights is None else np.asarray(weights, dtype=float)
    return _indices(W @ F / M, p, centre)


@dataclass
class OutputIndices:
    """Indices of one output. ``first[est]`` / ``total[est]`` are raw (unclipped) ``(p,)`` arrays;
    ``*_ci[est]`` are ``(p, 2)`` bootstrap percentile intervals and ``*_se[est]`` bootstrap standard
    errors (None without bootstrap). ``M`` is the number of blocks used, ``excluded_blocks`` the row
    indices of A removed (with the same rows of B and every C_i) because some output among them was
    not finite, ``nonfinite_rows`` the design rows with non-finite values."""

    first: dict[str, np.ndarray]
    total: dict[str, np.ndarray]
    first_ci: dict[str, np.ndarray] | None
    total_ci: dict[str, np.ndarray] | None
    first_se: dict[str, np.ndarray] | None
    total_se: dict[str, np.ndarray] | None
    mean: float
    variance: float
    M: int
    excluded_blocks: np.ndarray
    nonfinite_rows: np.ndarray
    notes: list[str] = field(default_factory=list)

    @property
    def n_excluded(self) -> int:
        return int(len(self.excluded_blocks))

    def clipped(self) -> dict[str, dict[str, np.ndarray]]:
        """The reported view: negative estimates set to 0 (as the paper does); raw values untouched."""
        return {"first": {k: np.maximum(v, 0.0) for k, v in self.first.items()},
                "total": {k: np.maximum(v, 0.0) for k, v in self.total.items()}}

    def to_dict(self) -> dict:
        d = {"mean": self.mean, "variance": self.variance, "M": self.M, "n_excluded": self.n_excluded,
             "excluded_blocks": self.excluded_blocks, "nonfinite_rows": self.nonfinite_rows,
             "notes": self.notes, "raw": {"first": self.first, "total": self.total},
             "clipped": self.clipped()}
        for k in ("first_ci", "total_ci", "first_se", "total_se"):
            d[k] = getattr(self, k)
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> OutputIndices:
        def arrs(x):
            return None if x is None else {k: np.array(v, dtype=float) for k, v in x.items()}

        return cls(first=arrs(d["raw"]["first"]), total=arrs(d["raw"]["total"]),
                   first_ci=arrs(d["first_ci"]), total_ci=arrs(d["total_ci"]), first_se=arrs(d["first_se"]),
                   total_se=arrs(d["total_se"]), mean=_f(d["mean"]), variance=_f(d["variance"]),
                   M=int(d["M"]), excluded_blocks=np.array(d["excluded_blocks"], dtype=int),
                   nonfinite_rows=np.array(d["nonfinite_rows"], dtype=int), notes=list(d["notes"]))


def _f(x) -> float:
    return float("nan") if x is None else float(x)


@dataclass
class SobolResult:
    """Sobol' indices of every output of one design.

    Attributes:
        inputs: names of the varied inputs (the order of every index array).
        outputs: output name -> :class:`OutputIndices`.
        design: the design's config (sampler, M, seed, bounds, held values).
        analysis: bootstrap size, confidence level, bootstrap seed, centring, estimator names.
        config: free-form study configuration (recorded in the JSON).
        data: the raw outputs (in memory only; studies save them as NPZ).
    """

    inputs: tuple[str, ...]
    outputs: dict[str, OutputIndices]
    design: dict
    analysis: dict
    config: dict = field(default_factory=dict)
    data: dict | None = field(default=None, repr=False)

    def _out(self, output: str | None) -> OutputIndices:
        if output is None:
            if len(self.outputs) != 1:
                raise ValueError(f"several outputs {list(self.outputs)}: name one")
            output = next(iter(self.outputs))
        if output not in self.outputs:
            raise KeyError(f"no output {output!r}; outputs are {list(self.outputs)}")
        return self.outputs[output]

    def S(self, output: str | None = None, estimator: str = PRIMARY[0], clipped: bool = False) -> np.ndarray:
        """First-order indices ``(p,)`` of one output (raw unless ``clipped``)."""
        o = self._out(output)
        return o.clipped()["first"][estimator] if clipped else o.first[estimator]

    def ST(self, output: str | None = None, estimator: str = PRIMARY[1], clipped: bool = False) -> np.ndarray:
        """Total-order indices ``(p,)`` of one output (raw unless ``clipped``)."""
        o = self._out(output)
        return o.clipped()["total"][estimator] if clipped else o.total[estimator]

    def summary(self, first: str = PRIMARY[0], total: str = PRIMARY[1]) -> str:
        """A plain-text table of raw indices with their intervals."""
        lines = []
        for name, o in self.outputs.items():
            lines.append(f"{name}: mean {o.mean:.6g}, variance {o.variance:.6g}, M used {o.M}"
                         f" ({o.n_excluded} blocks excluded)")
            for j, inp in enumerate(self.inputs):
                s, t = o.first[first][j], o.total[total][j]
                ci = ""
                if o.first_ci is not None:
                    a, b = o.first_ci[first][j]
                    c, d = o.total_ci[total][j]
                    ci = f"  S [{a:+.3f}, {b:+.3f}]  ST [{c:+.3f}, {d:+.3f}]"
                lines.append(f"  {inp:>12s}  S {s:+.4f}  ST {t:+.4f}{ci}")
            lines.extend(f"  note: {n}" for n in o.notes)
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"kind": "sobol", "version": 1, "inputs": list(self.inputs), "design": self.design,
                "analysis": self.analysis, "config": self.config,
                "outputs": {k: v.to_dict() for k, v in self.outputs.items()}}

    def to_json(self, path: str | Path) -> Path:
        return write_json(path, self.to_dict())

    @classmethod
    def from_dict(cls, d: Mapping) -> SobolResult:
        if d.get("kind") != "sobol":
            raise ValueError(f"not a Sobol result (kind {d.get('kind')!r})")
        return cls(inputs=tuple(d["inputs"]), design=dict(d["design"]), analysis=dict(d["analysis"]),
                   config=dict(d.get("config") or {}),
                   outputs={k: OutputIndices.from_dict(v) for k, v in d["outputs"].items()})

    @classmethod
    def load(cls, path: str | Path) -> SobolResult:
        return cls.from_dict(read_json(path))


def _analyze_one(name: str, y: np.ndarray, design, *, n_boot: int, conf_level: float,
                 rng: np.random.Generator, centre: bool) -> OutputIndices:
    yA, yB, yC = design.split(y)
    finite = np.isfinite(y)
    nonfinite_rows = np.flatnonzero(~finite)
    keep = np.isfinite(yA) & np.isfinite(yB) & np.isfinite(yC).all(axis=0)
    excluded = np.flatnonzero(~keep)
    M = int(keep.sum())
    notes: list[str] = []
    if len(excluded):
        msg = (f"output {name!r}: {len(nonfinite_rows)} non-finite row(s); {len(excluded)} of {design.M} "
               f"blocks excluded (row j of A, B and every C_i), {M} used")
        notes.append(msg)
        warnings.warn(msg, stacklevel=3)
    if M < 2:
        raise ValueError(f"output {name!r}: only {M} of {design.M} blocks have finite values in A, B and "
                         f"every C_i (non-finite rows: {nonfinite_rows[:10].tolist()}...); need at least 2")
    yA, yB, yC = yA[keep], yB[keep], yC[:, keep]
    p = design.p
    allv = np.concatenate([yA, yB, yC.ravel()])
    mean = float(allv.mean())
    yab = np.concatenate([yA, yB])
    # constant up to rounding (relative spread below 1e-12): every index would be noise over noise
    variance = 0.0 if np.ptp(yab) <= 1e-12 * np.abs(yab).max() else float(yab.var())
    est = {k: v[0] for k, v in sobol_moments(yA, yB, yC, centre=centre).items()}
    if not variance > 0:
        msg = f"output {name!r} is constant over A and B (variance 0): its indices are undefined (NaN)"
        notes.append(msg)
        warnings.warn(msg, stacklevel=3)
    for k, v in est.items():
        if not np.all(np.isfinite(v)) and variance > 0:
            notes.append(f"output {name!r}: estimator {k} is not finite (its own variance term is 0)")
    first = {e: est["S_" + e] for e in FIRST_ESTIMATORS}
    total = {e: est["ST_" + e] for e in TOTAL_ESTIMATORS}
    ci = se = None
    if n_boot:
        yA0, yB0, yC0 = yA, yB, yC
        if centre:
            c = allv.mean()
            yA0, yB0, yC0 = yA - c, yB - c, yC - c
        F = _features(yA0, yB0, yC0)
        reps: dict[str, list[np.ndarray]] = {k: [] for k in est}
        step = max(1, min(n_boot, 2_000_000 // M))
        for start in range(0, n_boot, step):
            b = min(step, n_boot - start)
            idx = rng.integers(0, M, size=(b, M)) + (np.arange(b) * M)[:, None]
            W = np.bincount(idx.ravel(), minlength=b * M).reshape(b, M).astype(float)
            for k, v in _indices(W @ F / M, p, centre).items():
                reps[k].append(v)
        R = {k: np.concatenate(v, axis=0) for k, v in reps.items()}
        q = [(1 - conf_level) / 2, (1 + conf_level) / 2]
        ci, se = {}, {}
        for k, r in R.items():
            bad = ~np.isfinite(r).all(axis=1)
            if bad.any() and variance > 0:
                notes.append(f"output {name!r}: {int(bad.sum())} of {n_boot} bootstrap resamples gave a "
                             f"non-finite {k} (constant resample) and are left out of its interval")
            good = r[~bad]
            if len(good) >= 2:
                ci[k] = np.quantile(good, q, axis=0).T
                se[k] = good.std(axis=0, ddof=1)
            else:
                ci[k] = np.full((p, 2), np.nan)
                se[k] = np.full(p, np.nan)
        ci_f = {e: ci["S_" + e] for e in FIRST_ESTIMATORS}
        ci_t = {e: ci["ST_" + e] for e in TOTAL_ESTIMATORS}
        se_f = {e: se["S_" + e] for e in FIRST_ESTIMATORS}
        se_t = {e: se["ST_" + e] for e in TOTAL_ESTIMATORS}
    else:
        ci_f = ci_t = se_f = se_t = None
    return OutputIndices(first=first, total=total, first_ci=ci_f, total_ci=ci_t, first_se=se_f, total_se=se_t,
                         mean=mean, variance=variance, M=M, excluded_blocks=excluded,
                         nonfinite_rows=nonfinite_rows, notes=notes)


def analyze_sobol(design, outputs, *, n_boot: int = 1000, conf_level: float = 0.95, seed: int | None = 0,
                  centre: bool = True, transforms: Transforms | None = None,
                  config: Mapping | None = None) -> SobolResult:
    """Sobol' indices of every output from evaluations of a whole Saltelli design.

    Args:
        design: a :class:`uq.SaltelliDesign` (rows ``[A; B; C_1; ...; C_p]``).
        outputs: the evaluations, as an evaluator returns them (``(n,)``, ``(n, k)`` or a mapping).
        n_boot: bootstrap resamples (0 for none). Each resample draws M block indices with replacement
            and takes those rows of A, B and every C_i together.
        conf_level: level of the percentile intervals.
        seed: seed of the bootstrap.
        centre: centre each output on its mean first (False reproduces the uncentred paper formulas).
        transforms: extra outputs computed from these (e.g. :data:`uq.LOG1P_CQI`).
        config: recorded in the result as is.

    Returns:
        A :class:`SobolResult`. Blocks with a non-finite output are excluded for that output and
        reported (``n_excluded``, ``excluded_blocks``, ``notes`` and a warning).
    """
    if not 0 < conf_level < 1:
        raise ValueError(f"conf_level must be in (0, 1); got {conf_level}")
    if n_boot < 0 or n_boot == 1:
        raise ValueError(f"n_boot must be 0 (no bootstrap) or >= 2; got {n_boot}")
    outs = apply_transforms(normalize_outputs(outputs, design.n), transforms)
    rng = np.random.default_rng(seed)
    res = {k: _analyze_one(k, v, design, n_boot=n_boot, conf_level=conf_level, rng=rng, centre=centre)
           for k, v in outs.items()}
    analysis = {"n_boot": n_boot, "conf_level": conf_level, "boot_seed": seed, "centre": centre,
                "interval": "bootstrap percentile, rows of A, B and C_i resampled jointly",
                "first_estimators": list(FIRST_ESTIMATORS), "total_estimators": list(TOTAL_ESTIMATORS),
                "primary": list(PRIMARY), "transforms": sorted(transforms or {})}
    return SobolResult(inputs=tuple(design.names), outputs=res, design=design.config(), analysis=analysis,
                       config=to_jsonable(dict(config or {})), data=outs)


def sobol(evaluator: Evaluator, design, *, transforms: Transforms | None = None, **kwargs) -> SobolResult:
    """Evaluate the whole design in one call (``evaluator(design.X)``) and analyse it.

    Keyword arguments go to :func:`analyze_sobol`.
    """
    outs = evaluate(evaluator, design.X)
    return analyze_sobol(design, outs, transforms=transforms, **kwargs)
