"""Sampling designs: input boxes and the paper's Saltelli scheme (MODEL.md section 10).

The paper's scheme: two independent base matrices A and B of ``M x p`` samples, and for every input i
a matrix ``C_i`` equal to B with column i taken from A. ``y_A`` and ``y_Ci`` then share only ``x_i``
(first order), ``y_B`` and ``y_Ci`` share every input except ``x_i`` (total order). The whole design
is the ``M (p + 2)`` rows ``[A; B; C_1; ...; C_p]`` (row blocks in that order), evaluated as one batch.

In SALib's naming (``AB_i`` = A with column i from B) the paper's ``C_i`` is ``AB_i`` with A and B
swapped: SALib's A is our B, SALib's B is our A, SALib's ``AB_i`` is our ``C_i``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

from warpnet.params import SPACE, ParameterSpace

__all__ = ["Box", "noise_box", "as_space", "embed", "SaltelliDesign", "SAMPLERS", "NOISE_PREFIX"]

SAMPLERS = ("random", "lhs", "sobol")
"""Base samplers: plain Monte Carlo, Latin hypercube, scrambled Sobol' (M a power of two)."""

NOISE_PREFIX = "noise_"
"""Input named ``noise_<target input>``: additive observation noise on that target input."""


@dataclass(frozen=True)
class Box:
    """Independent uniform inputs on ``[lower, upper]`` with free names (for inputs outside the 18
    scenario inputs: analytic test functions, observation noise).

    Args:
        names: input names, unique.
        lower: lower bounds, one per name.
        upper: upper bounds, one per name; each must exceed its lower bound.
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray

    def __init__(self, names: Sequence[str], lower: Sequence[float] | float, upper: Sequence[float] | float):
        names = tuple(str(n) for n in names)
        if not names:
            raise ValueError("a Box needs at least one input")
        if len(set(names)) != len(names):
            raise ValueError(f"input names repeat: {list(names)}")
        lo = np.broadcast_to(np.asarray(lower, dtype=float), (len(names),)).copy()
        hi = np.broadcast_to(np.asarray(upper, dtype=float), (len(names),)).copy()
        _check_bounds(names, lo, hi)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @property
    def dim(self) -> int:
        return len(self.names)

    @property
    def mean(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"input {name!r} is not in this box; it has {list(self.names)}") from None

    def __repr__(self) -> str:
        return f"Box({list(self.names)})"


def noise_box(names: Sequence[str] = ("X_D", "Y_D", "Z_D"), half_width: float = 4.8) -> Box:
    """Additive observation noise ``U[-h, h]`` on the named target inputs, as design inputs named
    ``noise_<name>`` (the Active-Control perception study: h = 4.8 m on each position coordinate)."""
    h = float(half_width)
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"noise half-width must be finite and > 0; got {half_width}")
    for n in names:
        SPACE.index(n)  # raises on unknown names
    return Box([NOISE_PREFIX + n for n in names], -h, h)


def as_space(space: ParameterSpace | Box | Sequence[str] | None) -> ParameterSpace | Box:
    """A ParameterSpace or Box from a space, a list of scenario input names, or None (all 18)."""
    if space is None:
        return SPACE
    if isinstance(space, (ParameterSpace, Box)):
        _check_bounds(space.names, np.asarray(space.lower, float), np.asarray(space.upper, float))
        return space
    if isinstance(space, str):
        space = [space]
    return ParameterSpace(list(space))


def _check_bounds(names: Sequence[str], lo: np.ndarray, hi: np.ndarray) -> None:
    for n, a, b in zip(names, lo, hi, strict=True):
        if not (np.isfinite(a) and np.isfinite(b)):
            raise ValueError(f"bounds of {n} = ({a}, {b}) are not finite")
        if not a < b:
            what = "empty" if a == b else "inverted"
            raise ValueError(f"bounds of {n} = ({a}, {b}) are {what}: need lower < upper")


def base_row(base: np.ndarray | Mapping[str, float] | None, full_space: ParameterSpace | Box) -> np.ndarray:
    """The full-space row of held values: the means, overridden by ``base`` (mapping or full row)."""
    row = np.asarray(full_space.mean, dtype=float).copy()
    if base is None:
        return row
    if isinstance(base, Mapping):
        for k, v in base.items():
            row[full_space.index(k)] = float(v)
    else:
        b = np.asarray(base, dtype=float).reshape(-1)
        if b.shape != row.shape:
            raise ValueError(f"base has {b.size} values; expected {row.size} for {list(full_space.names)}")
        row = b.copy()
    if not np.all(np.isfinite(row)):
        bad = [n for n, v in zip(full_space.names, row, strict=True) if not np.isfinite(v)]
        raise ValueError(f"base values of {bad} are not finite")
    return row


def embed(x_sub: np.ndarray, names: Sequence[str], full_space: ParameterSpace | Box | None = SPACE,
          base: np.ndarray | Mapping[str, float] | None = None) -> np.ndarray:
    """Rows of ``full_space`` with the ``names`` columns from ``x_sub`` and the rest held at ``base``
    (default: means). With ``full_space=None`` returns ``x_sub`` itself."""
    x_sub = np.asarray(x_sub, dtype=float)
    if x_sub.ndim != 2 or x_sub.shape[1] != len(names):
        raise ValueError(f"values must have shape (n, {len(names)}) for {list(names)}; got {x_sub.shape}")
    if full_space is None:
        return x_sub
    missing = [n for n in names if n not in full_space.names]
    if missing:
        raise ValueError(f"input(s) {missing} are not in the full space {list(full_space.names)}; "
                         "pass full_space=None to evaluate the design's own columns")
    out = np.repeat(base_row(base, full_space)[None, :], len(x_sub), axis=0)
    for j, n in enumerate(names):
        out[:, full_space.index(n)] = x_sub[:, j]
    return out


def _unit_sample(sampler: str, n: int, d: int, seed: int | None) -> np.ndarray:
    """``(n, d)`` samples on the unit cube."""
    if sampler == "random":
        return np.random.default_rng(seed).random((n, d))
    cls = qmc.Sobol if sampler == "sobol" else qmc.LatinHypercube
    try:
        engine = cls(d, scramble=True, rng=seed)
    except TypeError:  # SciPy < 1.15 names it seed
        engine = cls(d, scramble=True, seed=seed)
    if sampler == "sobol":
        return engine.random_base2(int(np.log2(n)))
    return engine.random(n)


class SaltelliDesign:
    """The paper's Saltelli design over a subset of inputs, the others held at ``base``.

    The base sample is one ``(M, 2p)`` draw of the chosen sampler; its first p columns are A, its last
    p columns B (the usual construction, so A and B are independent for every sampler).

    Args:
        space: the varied inputs: a ParameterSpace, a Box, a list of scenario input names, or None
            (all 18).
        M: base sample size (rows of A and of B), at least 2; a power of two for ``"sobol"``.
        sampler: ``"random"`` (plain Monte Carlo, the default: the bootstrap assumes i.i.d. rows),
            ``"lhs"`` (Latin hypercube) or ``"sobol"`` (scrambled Sobol', scipy.stats.qmc).
        seed: seed of the base sample; the same seed gives the same design.
        base: values of the held inputs (mapping name -> value or a full row); default their means.
        full_space: the space the evaluator expects (default: all 18 scenario inputs); None to hand
            the evaluator the design's own columns only (analytic functions, observation noise).

    Attributes:
        A, B: ``(M, p)`` base matrices in physical units.
        X_sub: ``(n, p)`` design over the varied inputs, rows ``[A; B; C_1; ...; C_p]``.
        X: ``(n, d_full)`` rows ready for the evaluator (held columns filled), or ``X_sub`` when
            ``full_space`` is None.
    """

    def __init__(self, space: ParameterSpace | Box | Sequence[str] | None = None, M: int = 500, *,
                 sampler: str = "random", seed: int | None = 0,
                 base: np.ndarray | Mapping[str, float] | None = None,
                 full_space: ParameterSpace | Box | None = SPACE):
        self.space = as_space(space)
        if isinstance(M, bool) or not isinstance(M, (int, np.integer)):
            raise TypeError(f"M must be an integer; got {M!r}")
        M = int(M)
        if M < 2:
            raise ValueError(f"M = {M}: a Saltelli design needs M >= 2 base rows (variances need two)")
        if sampler not in SAMPLERS:
            raise ValueError(f"unknown sampler {sampler!r}; allowed {list(SAMPLERS)}")
        if sampler == "sobol" and M & (M - 1):
            lo = 1 << (M.bit_length() - 1)
            raise ValueError(f"M = {M}: the scrambled Sobol' sampler needs a power of two "
                             f"(nearest {lo} or {2 * lo}); or use sampler='lhs' or 'random'")
        self.M, self.sampler, self.seed = M, sampler, seed
        self.full_space = full_space
        self.base = None if full_space is None else base_row(base, full_space)
        p = self.p
        lo, hi = np.asarray(self.space.lower, float), np.asarray(self.space.upper, float)
        u = _unit_sample(sampler, M, 2 * p, seed)
        self.A = lo + u[:, :p] * (hi - lo)
        self.B = lo + u[:, p:] * (hi - lo)
        blocks = [self.A, self.B]
        for i in range(p):
            c = self.B.copy()
            c[:, i] = self.A[:, i]
            blocks.append(c)
        self.X_sub = np.concatenate(blocks, axis=0)
        self.X = embed(self.X_sub, self.names, full_space, self.base)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.space.names)

    @property
    def p(self) -> int:
        return len(self.names)

    @property
    def n(self) -> int:
        """Number of evaluations, ``M (p + 2)``."""
        return self.M * (self.p + 2)

    @property
    def lower(self) -> np.ndarray:
        return np.asarray(self.space.lower, float)

    @property
    def upper(self) -> np.ndarray:
        return np.asarray(self.space.upper, float)

    def split(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(y_A (M, ...), y_B (M, ...), y_C (p, M, ...))`` from values over the design's rows (one
        output ``(n,)``, or rows of a matrix such as ``X``)."""
        y = np.asarray(y)
        if y.ndim == 0 or y.shape[0] != self.n:
            raise ValueError(f"values have shape {y.shape}; the design has {self.n} rows = M (p + 2) "
                             f"= {self.M} x {self.p + 2}")
        M = self.M
        return y[:M], y[M:2 * M], y[2 * M:].reshape(self.p, M, *y.shape[1:])

    def config(self) -> dict:
        """JSON-ready description (with the seed, the design is reproducible from it)."""
        return {
            "scheme": "saltelli (paper): rows [A; B; C_1..C_p], C_i = B with column i from A",
            "names": list(self.names), "lower": self.lower.tolist(), "upper": self.upper.tolist(),
            "M": self.M, "p": self.p, "n": self.n, "sampler": self.sampler, "seed": self.seed,
            "full_names": None if self.full_space is None else list(self.full_space.names),
            "base": None if self.base is None else self.base.tolist(),
        }

    @classmethod
    def from_config(cls, cfg: Mapping) -> SaltelliDesign:
        """Rebuild a design from :meth:`config` (regenerated from its seed)."""
        names = list(cfg["names"])
        full_names = cfg.get("full_names")
        if full_names is None:
            full = None
        elif tuple(full_names) == tuple(SPACE.names):
            full = SPACE
        else:
            full = ParameterSpace(full_names)
        if all(n in SPACE.names for n in names):
            space: ParameterSpace | Box = ParameterSpace(names, bounds=dict(zip(
                names, zip(cfg["lower"], cfg["upper"], strict=True), strict=True)))
        else:
            space = Box(names, cfg["lower"], cfg["upper"])
        return cls(space, int(cfg["M"]), sampler=cfg["sampler"], seed=cfg["seed"], base=cfg.get("base"),
                   full_space=full)

    def __repr__(self) -> str:
        return (f"SaltelliDesign({list(self.names)}, M={self.M}, sampler={self.sampler!r}, "
                f"seed={self.seed}, n={self.n})")
