r"""First-order Taylor (perturbation) propagation of input uncertainty.

``E[y] ~ y(x0)`` and ``Var[y] ~ sum_i (dy/dx_i)^2 sigma_i^2`` with the gradient from finite
differences: forward ``(y(x0 + delta_i e_i) - y(x0)) / delta_i`` (the paper's scheme; 1 + p runs) or
central ``(y(x0 + delta_i e_i) - y(x0 - delta_i e_i)) / (2 delta_i)`` (1 + 2p runs). All runs are
one batch: rows ``[x0; x0 + delta_1 e_1; ...; x0 + delta_p e_p (; x0 - delta_1 e_1; ...)]``.
Exact for a linear model, whatever delta.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from warpnet.params import SPACE, ParameterSpace

from .designs import Box, as_space, embed
from .evaluators import Evaluator, Transforms, evaluate
from .results import read_json, to_jsonable, write_json

__all__ = ["perturbation_points", "analyze_perturbation", "perturbation", "PerturbationResult", "per_input",
           "resolve_space"]

SCHEMES = ("forward", "central")


def resolve_space(space, *mappings) -> ParameterSpace | Box:
    """The input space: ``space`` if given, else the keys of the first mapping among ``mappings``."""
    if space is not None:
        return as_space(space)
    for m in mappings:
        if isinstance(m, Mapping):
            return as_space(list(m))
    raise ValueError("say which inputs vary: pass space= (names, ParameterSpace or Box), or give the "
                     "nominal values, sigmas or distributions as a mapping name -> value")


def per_input(values, names: Sequence[str], what: str, default: np.ndarray | None = None) -> np.ndarray:
    """``(p,)`` float array from a scalar, a sequence in ``names`` order, or a mapping over ``names``."""
    p = len(names)
    if values is None:
        if default is None:
            raise ValueError(f"{what} are required")
        return np.asarray(default, dtype=float).copy()
    if isinstance(values, Mapping):
        extra = set(values) - set(names)
        missing = [n for n in names if n not in values]
        if extra or (missing and default is None):
            raise ValueError(f"{what}: inputs {sorted(extra)} are not varied and {missing} are missing; "
                             f"varied inputs are {list(names)}")
        base = np.full(p, np.nan) if default is None else np.asarray(default, dtype=float).copy()
        for j, n in enumerate(names):
            if n in values:
                base[j] = float(values[n])
        out = base
    else:
        out = np.asarray(values, dtype=float)
        if out.ndim == 0:
            out = np.full(p, float(out))
        if out.shape != (p,):
            raise ValueError(f"{what} have shape {out.shape}; expected ({p},) for inputs {list(names)}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{what} must be finite; got {out.tolist()}")
    return out


def perturbation_points(x0: np.ndarray, delta: np.ndarray, scheme: str = "forward") -> np.ndarray:
    """The ``(1 + p)`` (forward) or ``(1 + 2p)`` (central) rows of one perturbation batch."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; allowed {list(SCHEMES)}")
    x0, delta = np.asarray(x0, dtype=float), np.asarray(delta, dtype=float)
    if np.any(delta == 0):
        raise ValueError(f"finite-difference steps must be non-zero; got {delta.tolist()}")
    rows = [x0[None, :], x0 + np.diag(delta)]
    if scheme == "central":
        rows.append(x0 - np.diag(delta))
    return np.concatenate(rows, axis=0)


@dataclass
class PerturbationResult:
    """First-order Taylor estimates per output: ``mean[out]`` (= y(x0)), ``variance[out]``,
    ``gradient[out]`` ``(p,)``; the inputs, nominal point, sigmas, steps and scheme used."""

    inputs: tuple[str, ...]
    nominal: np.ndarray
    sigmas: np.ndarray
    delta: np.ndarray
    scheme: str
    mean: dict[str, float]
    variance: dict[str, float]
    gradient: dict[str, np.ndarray]
    config: dict = field(default_factory=dict)
    X: np.ndarray | None = field(default=None, repr=False)
    outputs: dict | None = field(default=None, repr=False)

    def std(self, output: str) -> float:
        return float(np.sqrt(self.variance[output]))

    @property
    def n_runs(self) -> int:
        return (1 + len(self.inputs)) if self.scheme == "forward" else (1 + 2 * len(self.inputs))

    def to_dict(self) -> dict:
        return {"kind": "perturbation", "version": 1, "inputs": list(self.inputs), "nominal": self.nominal,
                "sigmas": self.sigmas, "delta": self.delta, "scheme": self.scheme, "n_runs": self.n_runs,
                "mean": self.mean, "variance": self.variance, "gradient": self.gradient,
                "config": self.config,
                "runs": None if self.outputs is None else {"X": self.X, "outputs": self.outputs}}

    def to_json(self, path: str | Path) -> Path:
        return write_json(path, self.to_dict())

    @classmethod
    def from_dict(cls, d: Mapping) -> PerturbationResult:
        runs = d.get("runs") or {}
        return cls(inputs=tuple(d["inputs"]), nominal=np.array(d["nominal"], float),
                   sigmas=np.array(d["sigmas"], float), delta=np.array(d["delta"], float), scheme=d["scheme"],
                   mean={k: float(v) for k, v in d["mean"].items()},
                   variance={k: float(v) for k, v in d["variance"].items()},
                   gradient={k: np.array(v, float) for k, v in d["gradient"].items()},
                   config=dict(d.get("config") or {}),
                   X=None if "X" not in runs else np.array(runs["X"], float),
                   outputs=None if "outputs" not in runs else {k: np.array(v, float)
                                                              for k, v in runs["outputs"].items()})

    @classmethod
    def load(cls, path: str | Path) -> PerturbationResult:
        return cls.from_dict(read_json(path))


def analyze_perturbation(outputs: Mapping[str, np.ndarray], *, inputs: Sequence[str], nominal: np.ndarray,
                         sigmas: np.ndarray, delta: np.ndarray, scheme: str, X: np.ndarray | None = None,
                         config: Mapping | None = None) -> PerturbationResult:
    """Mean, variance and gradient per output from the evaluated batch of :func:`perturbation_points`.

    Raises:
        ValueError: an output is not finite at some run (naming the output and the runs), since a
            gradient cannot be formed without it.
    """
    p = len(inputs)
    n = 1 + p if scheme == "forward" else 1 + 2 * p
    mean, var, grad = {}, {}, {}
    for name, y in outputs.items():
        y = np.asarray(y, dtype=float)
        if y.shape != (n,):
            raise ValueError(f"output {name!r} has shape {y.shape}; a {scheme} perturbation batch "
                             f"has {n} rows")
        bad = np.flatnonzero(~np.isfinite(y))
        if len(bad):
            labels = ["nominal" if r == 0 else f"{'+' if r <= p else '-'}{inputs[(r - 1) % p]}" for r in bad]
            raise ValueError(f"output {name!r} is not finite at run(s) {labels}: no gradient without them")
        if scheme == "forward":
            g = (y[1:] - y[0]) / delta
        else:
            g = (y[1:p + 1] - y[p + 1:]) / (2 * delta)
        mean[name] = float(y[0])
        var[name] = float(np.sum((g * sigmas) ** 2))
        grad[name] = g
    return PerturbationResult(inputs=tuple(inputs), nominal=np.asarray(nominal, float),
                              sigmas=np.asarray(sigmas, float), delta=np.asarray(delta, float), scheme=scheme,
                              mean=mean, variance=var, gradient=grad, config=to_jsonable(dict(config or {})),
                              X=X, outputs={k: np.asarray(v, float) for k, v in outputs.items()})


def perturbation(evaluator: Evaluator, nominal=None, sigmas=None, delta=1.0, scheme: str = "forward", *,
                 space: ParameterSpace | Box | Sequence[str] | None = None,
                 full_space: ParameterSpace | Box | None = SPACE, base=None,
                 transforms: Transforms | None = None) -> PerturbationResult:
    """First-order Taylor mean and variance of every output, from one batch of 1 + p (or 1 + 2p) runs.

    Args:
        evaluator: batched model.
        nominal: the point x0 over the varied inputs (mapping, sequence, or None for their means).
        sigmas: input standard deviations (scalar, sequence or mapping).
        delta: finite-difference steps in the inputs' units (scalar or per input); the paper uses
            1 m on the simulator and 0.001 on the surrogate.
        scheme: ``"forward"`` (the paper's) or ``"central"``.
        space: the varied inputs (default: the keys of ``nominal`` or ``sigmas``).
        full_space: the space the evaluator expects (default all 18; None for the varied columns only).
        base: held values of the other inputs (default their means).
        transforms: extra outputs computed from the raw ones.
    """
    sp = resolve_space(space, nominal, sigmas)
    names = tuple(sp.names)
    x0 = per_input(nominal, names, "nominal values", default=np.asarray(sp.mean, float))
    sig = per_input(sigmas, names, "sigmas")
    if np.any(sig < 0):
        raise ValueError(f"sigmas must be >= 0; got {sig.tolist()}")
    dl = per_input(delta, names, "steps delta")
    rows = perturbation_points(x0, dl, scheme)
    X = embed(rows, names, full_space, base)
    outs = evaluate(evaluator, X, transforms=transforms)
    cfg = {"full_names": None if full_space is None else list(full_space.names)}
    return analyze_perturbation(outs, inputs=names, nominal=x0, sigmas=sig, delta=dl, scheme=scheme, X=X,
                                config=cfg)
