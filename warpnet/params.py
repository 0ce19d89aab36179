"""The 18 scenario inputs of a capture (MODEL.md section 8): names, bounds, units, validation.

Scenario matrices are ``(n, 18)`` float arrays in the *physical units of the table* (m, deg, deg/s, N),
columns in :data:`NAMES` order. :meth:`ParameterSpace.to_si` converts to SI (rad, rad/s) for the
simulator. The record form is a mapping ``name -> (n,) array`` (a dict, or a NumPy structured array).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Param", "ParameterSpace", "NAMES", "TARGET_NAMES", "CONTROL_NAMES", "SPACE"]


@dataclass(frozen=True)
class Param:
    name: str
    lower: float
    upper: float
    unit: str
    meaning: str

    @property
    def mean(self) -> float:
        return 0.5 * (self.lower + self.upper)

    @property
    def to_si(self) -> float:
        """Factor from the table's unit to SI."""
        return np.pi / 180.0 if self.unit in ("deg", "deg/s") else 1.0


_PARAMS = (
    Param("X_D", -9.0, 9.0, "m", "target CoM x"),
    Param("Y_D", -9.0, 9.0, "m", "target CoM y"),
    Param("Z_D", -60.0, -40.0, "m", "target CoM z"),
    Param("O_Dx0", -180.0, 180.0, "deg", "3-2-1 Euler angle about x (roll)"),
    Param("O_Dy0", -180.0, 180.0, "deg", "3-2-1 Euler angle about y (pitch)"),
    Param("O_Dz0", -180.0, 180.0, "deg", "3-2-1 Euler angle about z (yaw)"),
    Param("w_Dx0", 1.0, 10.0, "deg/s", "target body rate about dx"),
    Param("w_Dy0", 1.0, 10.0, "deg/s", "target body rate about dy"),
    Param("w_Dz0", 5.0, 30.0, "deg/s", "target body rate about dz (axis)"),
    Param("psi_1", -180.0, 180.0, "deg", "MU1 thrust angle in the i-j plane"),
    Param("psi_2", -180.0, 180.0, "deg", "MU2 thrust angle in the i-j plane"),
    Param("psi_3", -180.0, 180.0, "deg", "MU3 thrust angle in the i-j plane"),
    Param("psi_4", -180.0, 180.0, "deg", "MU4 thrust angle in the i-j plane"),
    Param("theta_1", 35.0, 55.0, "deg", "MU1 thrust angle from -k"),
    Param("theta_2", 35.0, 55.0, "deg", "MU2 thrust angle from -k"),
    Param("theta_3", 35.0, 55.0, "deg", "MU3 thrust angle from -k"),
    Param("theta_4", 35.0, 55.0, "deg", "MU4 thrust angle from -k"),
    Param("F_T", 5.0, 12.0, "N", "thrust magnitude, same for all MUs"),
)

NAMES: tuple[str, ...] = tuple(p.name for p in _PARAMS)
TARGET_NAMES: tuple[str, ...] = NAMES[:9]
CONTROL_NAMES: tuple[str, ...] = NAMES[9:]


class ParameterSpace:
    """A set of named, bounded inputs (by default all 18 of MODEL.md section 8).

    Args:
        names: the inputs to include, in the order given (default: all 18, canonical order).
        bounds: optional overrides ``name -> (lower, upper)`` in the table's units.
    """

    def __init__(self, names: Sequence[str] | None = None,
                 bounds: Mapping[str, tuple[float, float]] | None = None):
        by_name = {p.name: p for p in _PARAMS}
        names = tuple(NAMES if names is None else names)
        unknown = [n for n in names if n not in by_name]
        if unknown:
            raise ValueError(f"unknown input name(s) {unknown}; allowed {list(NAMES)}")
        if len(set(names)) != len(names):
            raise ValueError(f"input names repeat: {list(names)}")
        params = []
        for n in names:
            p = by_name[n]
            if bounds and n in bounds:
                lo, hi = (float(b) for b in bounds[n])
                if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                    raise ValueError(f"bounds of {n} = ({lo}, {hi}) are invalid: need finite lower < upper")
                p = Param(n, lo, hi, p.unit, p.meaning)
            params.append(p)
        if bounds:
            extra = set(bounds) - set(names)
            if extra:
                raise ValueError(f"bounds given for input(s) not in this space: {sorted(extra)}")
        self.params: tuple[Param, ...] = tuple(params)

    # --- description -------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    @property
    def dim(self) -> int:
        return len(self.params)

    @property
    def lower(self) -> np.ndarray:
        return np.array([p.lower for p in self.params])

    @property
    def upper(self) -> np.ndarray:
        return np.array([p.upper for p in self.params])

    @property
    def bounds(self) -> np.ndarray:
        """(d, 2) array of (lower, upper) in the table's units."""
        return np.stack([self.lower, self.upper], axis=1)

    @property
    def mean(self) -> np.ndarray:
        """Midpoints of the bounds (the paper's 'means'; Fixed Control uses those of the controls)."""
        return np.array([p.mean for p in self.params])

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(p.unit for p in self.params)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"input {name!r} is not in this space; it has {list(self.names)}") from None

    def __repr__(self) -> str:
        return f"ParameterSpace({list(self.names)})"

    # --- conversion --------------------------------------------------------------------------
    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Map unit-cube samples ``(n, d)`` to physical units."""
        u = self._matrix(u, "unit-cube samples")
        return self.lower + u * (self.upper - self.lower)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        """Map physical values ``(n, d)`` to the unit cube."""
        x = self._matrix(x, "scenarios")
        return (x - self.lower) / (self.upper - self.lower)

    def to_si(self, x: np.ndarray) -> np.ndarray:
        """Physical table units to SI (deg -> rad, deg/s -> rad/s)."""
        x = self._matrix(x, "scenarios")
        return x * np.array([p.to_si for p in self.params])

    def from_records(self, records) -> np.ndarray:
        """``(n, d)`` matrix from a mapping or structured array ``name -> (n,)``."""
        if isinstance(records, np.ndarray) and records.dtype.names is not None:
            fields = records.dtype.names
            get = records.__getitem__
        elif isinstance(records, Mapping):
            fields = tuple(records.keys())
            get = records.__getitem__
        else:
            raise TypeError("records must be a mapping or a NumPy structured array of named columns")
        missing = [n for n in self.names if n not in fields]
        if missing:
            raise ValueError(f"records lack input(s) {missing}")
        cols = [np.atleast_1d(np.asarray(get(n), dtype=float)) for n in self.names]
        lens = {len(c) for c in cols}
        if len(lens) != 1:
            raise ValueError(f"record columns have different lengths {sorted(lens)}")
        return np.stack(cols, axis=1)

    def to_records(self, x: np.ndarray) -> dict[str, np.ndarray]:
        x = self._matrix(x, "scenarios")
        return {n: x[:, i].copy() for i, n in enumerate(self.names)}

    def full(self, x: np.ndarray, base: np.ndarray | Mapping[str, float] | None = None,
             space: ParameterSpace | None = None) -> np.ndarray:
        """Embed ``(n, d)`` values of this (sub)space into rows of ``space`` (default: all 18),
        the other columns held at ``base`` (default: that space's means)."""
        x = self._matrix(x, "scenarios")
        space = space or SPACE
        if base is None:
            row = space.mean
        elif isinstance(base, Mapping):
            row = space.mean.copy()
            for k, v in base.items():
                row[space.index(k)] = float(v)
        else:
            row = np.asarray(base, dtype=float).reshape(-1)
            if row.shape != (space.dim,):
                raise ValueError(f"base has shape {row.shape}; expected ({space.dim},)")
        out = np.repeat(row[None, :], len(x), axis=0)
        for j, n in enumerate(self.names):
            out[:, space.index(n)] = x[:, j]
        return out

    # --- validation --------------------------------------------------------------------------
    def validate(self, x: np.ndarray, *, what: str = "scenarios") -> np.ndarray:
        """Return ``x`` as a float64 ``(n, d)`` array, or raise ValueError naming the column, the row,
        the bad value and the allowed range."""
        x = self._matrix(x, what)
        bad = ~np.isfinite(x)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise ValueError(f"{what}: {self.params[c].name} (column {c}) of row {r} is {x[r, c]}: "
                             f"must be finite, in [{self.params[c].lower}, {self.params[c].upper}] "
                             f"{self.params[c].unit}")
        lo, hi = self.lower, self.upper
        tol = 1e-9 * (hi - lo)
        out = (x < lo - tol) | (x > hi + tol)
        if out.any():
            r, c = np.argwhere(out)[0]
            p = self.params[c]
            raise ValueError(f"{what}: {p.name} (column {c}) of row {r} is {x[r, c]:g} {p.unit}: "
                             f"allowed range [{p.lower:g}, {p.upper:g}] {p.unit}")
        return x

    def _matrix(self, x, what: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.ndim == 1 and x.shape[0] == self.dim:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ValueError(f"{what} must have shape (n, {self.dim}) for inputs {list(self.names)}; "
                             f"got {x.shape}")
        return x


SPACE = ParameterSpace()
"""All 18 inputs in canonical order."""
