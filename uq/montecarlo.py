"""Monte Carlo propagation: the reference against which the perturbation method is judged.

Inputs are drawn independently around a nominal point (normal with a given sigma, or uniform with a
given half-width), evaluated in one batch, and summarised per output by mean, variance, quantiles and
a histogram. Rows with a non-finite output are excluded for that output and reported.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats

from warpnet.params import SPACE, ParameterSpace

from .designs import Box, embed
from .evaluators import Evaluator, Transforms, apply_transforms, evaluate, normalize_outputs
from .perturbation import per_input, resolve_space
from .results import read_json, to_jsonable, write_json

__all__ = ["Normal", "Uniform", "mc_sample", "mc_design", "MCDesign", "mc_result", "analyze_mc",
           "monte_carlo", "MCResult", "OutputMoments", "QUANTILES"]

QUANTILES = (0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99)


@dataclass(frozen=True)
class Normal:
    """Normal input ``N(nominal, sigma^2)``."""

    sigma: float


@dataclass(frozen=True)
class Uniform:
    """Uniform input ``U[nominal - half_width, nominal + half_width]``."""

    half_width: float


def _dist(d, name: str) -> Normal | Uniform:
    if isinstance(d, (Normal, Uniform)):
        out = d
    elif isinstance(d, tuple) and len(d) == 2 and d[0] in ("normal", "uniform"):
        out = Normal(float(d[1])) if d[0] == "normal" else Uniform(float(d[1]))
    else:
        raise TypeError(f"distribution of {name}: expected Normal(sigma), Uniform(half_width), "
                        f"('normal', sigma) or ('uniform', half_width); got {d!r}")
    w = out.sigma if isinstance(out, Normal) else out.half_width
    if not (np.isfinite(w) and w >= 0):
        raise ValueError(f"distribution of {name}: width must be finite and >= 0; got {w}")
    return out


def mc_sample(names: Sequence[str], nominal: np.ndarray, dists: Sequence[Normal | Uniform], n: int,
              seed: int | None = 0, bounds: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """``(n, p)`` independent draws; with ``bounds``, normals are truncated to them (so every draw is a
    valid scenario) and uniforms must fit inside them."""
    if isinstance(n, bool) or int(n) != n or n < 2:
        raise ValueError(f"Monte Carlo needs n >= 2 samples (an integer); got {n}")
    rng = np.random.default_rng(seed)
    out = np.empty((int(n), len(names)))
    for j, (name, d) in enumerate(zip(names, dists, strict=True)):
        mu = nominal[j]
        if isinstance(d, Uniform):
            lo, hi = mu - d.half_width, mu + d.half_width
            if bounds is not None and (lo < bounds[0][j] or hi > bounds[1][j]):
                raise ValueError(f"{name}: U[{lo:g}, {hi:g}] leaves the bounds [{bounds[0][j]:g}, "
                                 f"{bounds[1][j]:g}]")
            out[:, j] = rng.uniform(lo, hi, int(n))
        elif bounds is not None and d.sigma > 0:
            a, b = (bounds[0][j] - mu) / d.sigma, (bounds[1][j] - mu) / d.sigma
            out[:, j] = stats.truncnorm.rvs(a, b, loc=mu, scale=d.sigma, size=int(n), random_state=rng)
        else:
            out[:, j] = mu + d.sigma * rng.standard_normal(int(n))
    return out


@dataclass
class OutputMoments:
    """Monte Carlo summary of one output over its finite samples."""

    mean: float
    variance: float
    se_mean: float
    quantiles: dict[str, float]
    hist_counts: np.ndarray
    hist_edges: np.ndarray
    n_used: int
    excluded_rows: np.ndarray

    @property
    def n_excluded(self) -> int:
        return int(len(self.excluded_rows))

    @property
    def std(self) -> float:
        return float(np.sqrt(self.variance))

    def to_dict(self) -> dict:
        return {"mean": self.mean, "variance": self.variance, "std": self.std, "se_mean": self.se_mean,
                "quantiles": self.quantiles, "hist_counts": self.hist_counts, "hist_edges": self.hist_edges,
                "n_used": self.n_used, "n_excluded": self.n_excluded, "excluded_rows": self.excluded_rows}

    @classmethod
    def from_dict(cls, d: Mapping) -> OutputMoments:
        def f(x):
            return float("nan") if x is None else float(x)

        return cls(mean=f(d["mean"]), variance=f(d["variance"]), se_mean=f(d["se_mean"]),
                   quantiles={k: f(v) for k, v in d["quantiles"].items()},
                   hist_counts=np.array(d["hist_counts"], int), hist_edges=np.array(d["hist_edges"], float),
                   n_used=int(d["n_used"]), excluded_rows=np.array(d["excluded_rows"], int))


@dataclass
class MCResult:
    """Monte Carlo results: ``outputs[name]`` an :class:`OutputMoments`; the inputs, nominal point,
    distributions, sample size and seed; the samples themselves in memory (``X``, ``data``)."""

    inputs: tuple[str, ...]
    nominal: np.ndarray
    distributions: list[dict]
    n: int
    seed: int | None
    outputs: dict[str, OutputMoments]
    config: dict = field(default_factory=dict)
    X: np.ndarray | None = field(default=None, repr=False)
    data: dict | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        return {"kind": "montecarlo", "version": 1, "inputs": list(self.inputs), "nominal": self.nominal,
                "distributions": self.distributions, "n": self.n, "seed": self.seed, "config": self.config,
                "outputs": {k: v.to_dict() for k, v in self.outputs.items()}}

    def to_json(self, path: str | Path) -> Path:
        return write_json(path, self.to_dict())

    @classmethod
    def from_dict(cls, d: Mapping) -> MCResult:
        return cls(inputs=tuple(d["inputs"]), nominal=np.array(d["nominal"], float),
                   distributions=list(d["distributions"]), n=int(d["n"]), seed=d["seed"],
                   outputs={k: OutputMoments.from_dict(v) for k, v in d["outputs"].items()},
                   config=dict(d.get("config") or {}))

    @classmethod
    def load(cls, path: str | Path) -> MCResult:
        return cls.from_dict(read_json(path))


def analyze_mc(outputs, n: int, *, quantiles: Sequence[float] = QUANTILES, bins: int = 40,
               transforms: Transforms | None = None) -> dict[str, OutputMoments]:
    """Per-output mean, variance (ddof 1), standard error of the mean, quantiles and histogram."""
    outs = apply_transforms(normalize_outputs(outputs, n), transforms)
    res = {}
    for name, y in outs.items():
        ok = np.isfinite(y)
        excluded = np.flatnonzero(~ok)
        if len(excluded):
            warnings.warn(f"output {name!r}: {len(excluded)} of {n} Monte Carlo rows are not finite and are "
                          "excluded", stacklevel=2)
        v = y[ok]
        if len(v) < 2:
            raise ValueError(f"output {name!r}: only {len(v)} of {n} samples are finite; need at least 2")
        var = float(v.var(ddof=1))
        counts, edges = np.histogram(v, bins=bins)
        res[name] = OutputMoments(mean=float(v.mean()), variance=var, se_mean=float(np.sqrt(var / len(v))),
                                  quantiles={f"{q:g}": float(np.quantile(v, q)) for q in quantiles},
                                  hist_counts=counts, hist_edges=edges, n_used=int(len(v)),
                                  excluded_rows=excluded)
    return res


def _resolve(space, nominal, distributions):
    sp = resolve_space(space, nominal, distributions)
    names = tuple(sp.names)
    x0 = per_input(nominal, names, "nominal values", default=np.asarray(sp.mean, float))
    if isinstance(distributions, Mapping):
        missing = [k for k in names if k not in distributions]
        extra = set(distributions) - set(names)
        if missing or extra:
            raise ValueError(f"distributions: missing {missing}, not varied {sorted(extra)}; "
                             f"varied inputs are {list(names)}")
        dists = [_dist(distributions[k], k) for k in names]
    elif isinstance(distributions, (Normal, Uniform, str)) or (
            isinstance(distributions, tuple) and distributions and isinstance(distributions[0], str)):
        dists = [_dist(distributions, k) for k in names]  # one distribution for every input
    else:
        dists = list(distributions)
        if len(dists) != len(names):
            raise ValueError(f"{len(dists)} distributions for {len(names)} inputs {list(names)}")
        dists = [_dist(d, k) for d, k in zip(dists, names, strict=True)]
    return sp, names, x0, dists


@dataclass
class MCDesign:
    """The Monte Carlo sample: ``U`` over the varied inputs, ``X`` ready for the evaluator."""

    inputs: tuple[str, ...]
    nominal: np.ndarray
    distributions: list[Normal | Uniform]
    n: int
    seed: int | None
    truncate: bool
    U: np.ndarray
    X: np.ndarray
    full_names: tuple[str, ...] | None

    def config(self) -> dict:
        return to_jsonable({"inputs": list(self.inputs), "nominal": self.nominal, "n": self.n,
                            "seed": self.seed, "distributions": [describe(d) for d in self.distributions],
                            "truncate": self.truncate, "full_names": self.full_names})


def mc_design(nominal=None, distributions=None, n: int = 1000, seed: int | None = 0, *,
              space: ParameterSpace | Box | Sequence[str] | None = None,
              full_space: ParameterSpace | Box | None = SPACE, base=None, truncate: bool = False) -> MCDesign:
    """Draw the Monte Carlo sample of :func:`monte_carlo` (same arguments) without evaluating it."""
    if distributions is None:
        raise ValueError("distributions are required")
    sp, names, x0, dists = _resolve(space, nominal, distributions)
    bounds = (np.asarray(sp.lower, float), np.asarray(sp.upper, float)) if truncate else None
    U = mc_sample(names, x0, dists, n, seed, bounds)
    X = embed(U, names, full_space, base)
    return MCDesign(inputs=names, nominal=x0, distributions=dists, n=int(n), seed=seed, truncate=truncate,
                    U=U, X=X, full_names=None if full_space is None else tuple(full_space.names))


def mc_result(design: MCDesign, outputs, *, quantiles: Sequence[float] = QUANTILES, bins: int = 40,
              transforms: Transforms | None = None, config: Mapping | None = None) -> MCResult:
    """Summarise evaluations of an :class:`MCDesign`."""
    outs = apply_transforms(normalize_outputs(outputs, design.n), transforms)
    return MCResult(inputs=design.inputs, nominal=design.nominal,
                    distributions=[describe(d) for d in design.distributions], n=design.n, seed=design.seed,
                    outputs=analyze_mc(outs, design.n, quantiles=quantiles, bins=bins),
                    config=to_jsonable({**design.config(), **dict(config or {})}), X=design.X, data=outs)


def monte_carlo(evaluator: Evaluator, nominal=None, distributions=None, n: int = 1000,
                seed: int | None = 0, *,
                space: ParameterSpace | Box | Sequence[str] | None = None,
                full_space: ParameterSpace | Box | None = SPACE, base=None, truncate: bool = False,
                transforms: Transforms | None = None, quantiles: Sequence[float] = QUANTILES,
                bins: int = 40) -> MCResult:
    """Monte Carlo propagation of independent input distributions, all n runs in one batch.

    Args:
        evaluator: batched model.
        nominal: centre of each distribution (mapping, sequence or None for the inputs' means).
        distributions: per input ``Normal(sigma)`` / ``Uniform(half_width)`` (or ``("normal", s)``),
            as a mapping, a sequence, or one for every input.
        n: number of samples.
        seed: seed of the draws.
        space: the varied inputs (default: the keys of ``nominal`` or ``distributions``).
        full_space: the space the evaluator expects (default all 18; None for the varied columns).
        base: held values of the other inputs (default their means).
        truncate: truncate normals to the inputs' bounds (every draw a valid scenario; changes the
            distribution by the tail mass beyond the bounds).
        transforms: extra outputs.
        quantiles: quantile levels to report.
        bins: histogram bins.
    """
    d = mc_design(nominal, distributions, n, seed, space=space, full_space=full_space, base=base,
                  truncate=truncate)
    return mc_result(d, evaluate(evaluator, d.X), quantiles=quantiles, bins=bins, transforms=transforms)


def describe(d: Normal | Uniform) -> dict:
    return {"normal": d.sigma} if isinstance(d, Normal) else {"uniform": d.half_width}
