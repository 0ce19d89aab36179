"""Evaluators: calling a batched model on a whole design, and the glue to the warpnet simulator.

An evaluator is any callable ``f(X) -> Y`` with ``X`` an ``(n, d)`` matrix in physical units and
``Y`` an ``(n,)`` array (output ``"y"``), an ``(n, k)`` array (outputs ``"y0" .. "y{k-1}"``) or a
mapping ``name -> (n,)``. :func:`evaluate` normalises that to a dict of named float outputs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from warpnet.params import SPACE, TARGET_NAMES, ParameterSpace

from .designs import NOISE_PREFIX, Box, as_space, base_row
from .results import ChunkStore

__all__ = ["Evaluator", "Transforms", "normalize_outputs", "apply_transforms", "evaluate",
           "simulator_evaluator", "LOG1P_CQI"]

Evaluator = Callable[[np.ndarray], "np.ndarray | Mapping[str, np.ndarray]"]
Transforms = Mapping[str, "tuple[str, Callable[[np.ndarray], np.ndarray]] | Callable[[dict], np.ndarray]"]

LOG1P_CQI: dict = {"log1p_cqi": ("cqi", np.log1p)}
"""The transform the paper's CQI surrogate was trained on: log(1 + J)."""


def normalize_outputs(Y, n: int) -> dict[str, np.ndarray]:
    """Dict of float ``(n,)`` outputs from an evaluator's return value; raises on wrong shapes."""
    if isinstance(Y, Mapping):
        if not Y:
            raise ValueError("the evaluator returned an empty mapping")
        outs = {str(k): np.asarray(v, dtype=float) for k, v in Y.items()}
    else:
        arr = np.asarray(Y, dtype=float)
        if arr.ndim == 1:
            outs = {"y": arr}
        elif arr.ndim == 2:
            outs = {f"y{j}": arr[:, j] for j in range(arr.shape[1])}
        else:
            raise ValueError(f"evaluator output has shape {arr.shape}; expected (n,), (n, k) or a mapping "
                             f"of (n,) arrays with n = {n}")
    for k, v in outs.items():
        if v.shape != (n,):
            raise ValueError(f"evaluator output {k!r} has shape {v.shape}; expected ({n},), one value per "
                             "input row")
    return outs


def apply_transforms(outputs: Mapping[str, np.ndarray],
                     transforms: Transforms | None) -> dict[str, np.ndarray]:
    """Outputs plus transformed ones. ``transforms`` maps a new name to ``(source_name, func)`` or to a
    callable of the whole output dict. Non-finite results (log of a negative) are excluded later,
    like any non-finite output, and reported."""
    out = dict(outputs)
    for name, t in (transforms or {}).items():
        if name in out:
            raise ValueError(f"transform {name!r} would overwrite an output of the same name")
        with np.errstate(all="ignore"):
            if isinstance(t, tuple):
                src, func = t
                if src not in outputs:
                    raise ValueError(f"transform {name!r} needs output {src!r}; outputs are {list(outputs)}")
                v = func(np.asarray(outputs[src]))
            elif callable(t):
                v = t(dict(outputs))
            else:
                raise TypeError(f"transform {name!r} must be (source, func) or a callable of the outputs")
        v = np.asarray(v, dtype=float)
        n = len(next(iter(outputs.values())))
        if v.shape != (n,):
            raise ValueError(f"transform {name!r} returned shape {v.shape}; expected ({n},)")
        out[name] = v
    return out


def evaluate(evaluator: Evaluator, X: np.ndarray, *, transforms: Transforms | None = None,
             chunk_size: int | None = None, checkpoint: str | Path | None = None,
             progress: bool = False) -> dict[str, np.ndarray]:
    """Evaluate ``X`` (one call, or chunks of rows) and return named float outputs.

    Args:
        evaluator: batched model, see the module docstring.
        X: ``(n, d)`` inputs.
        transforms: extra outputs computed from the raw ones (see :func:`apply_transforms`).
        chunk_size: evaluate ``chunk_size`` rows per call (None: all rows in one call).
        checkpoint: directory for finished chunks; chunks already there are loaded, not re-evaluated
            (resume). Requires nothing else: the chunking is recorded in each chunk's key.
        progress: show a tqdm bar over chunks.
    """
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or len(X) == 0:
        raise ValueError(f"inputs must be a non-empty (n, d) matrix; got shape {X.shape}")
    n = len(X)
    cs = n if not chunk_size else int(chunk_size)
    if cs < 1:
        raise ValueError(f"chunk_size must be >= 1; got {chunk_size}")
    if cs >= n and checkpoint is None:
        return apply_transforms(normalize_outputs(evaluator(X), n), transforms)
    store = ChunkStore(checkpoint, X, cs) if checkpoint is not None else None
    nchunks = -(-n // cs)
    parts: list[dict[str, np.ndarray]] = []
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=n, unit="row", desc="evaluate")
    try:
        for k in range(nchunks):
            rows = slice(k * cs, min((k + 1) * cs, n))
            got = store.load(k) if store is not None else None
            if got is None:
                got = normalize_outputs(evaluator(X[rows]), rows.stop - rows.start)
                if store is not None:
                    store.save(k, got)
            if parts and set(got) != set(parts[0]):
                raise ValueError(f"chunk {k} returned outputs {sorted(got)}; earlier chunks "
                                 f"{sorted(parts[0])}")
            parts.append(got)
            if bar is not None:
                bar.update(rows.stop - rows.start)
    finally:
        if bar is not None:
            bar.close()
    outs = {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
    return apply_transforms(outs, transforms)


def simulator_evaluator(sim, space: ParameterSpace | Box | Sequence[str] | None = None,
                        outputs: Sequence[str] = ("cqi", "fuel"), controller=None,
                        base: np.ndarray | Mapping[str, float] | None = None,
                        observation_noise: float | Mapping[str, float] | None = None,
                        seed: int | None = 0) -> Callable[[np.ndarray], dict[str, np.ndarray]]:
    """An evaluator running ``sim.run`` on every row of its input matrix.

    The columns of the matrix are the inputs of ``space`` (default all 18); the other scenario inputs
    are held at ``base`` (default their means; with no controller the held controls are the
    Fixed-Control net). A column named ``noise_<target input>`` (see :func:`uq.noise_box`) is additive
    observation noise: the policy sees the true value plus that column.

    Without a controller each row is a full scenario: ``sim.run(scenarios)``. With one, the target
    columns go to ``sim.run(targets, controller=controller, observations=obs)``; the control columns
    are ignored (the controller sets them).

    Args:
        sim: object with ``run`` as ``warpnet.Simulator``; results with ``cqi``, ``fuel``, ``ok`` ...
        space: the inputs the matrix columns hold.
        outputs: result attributes to return (float; booleans become 0/1).
        controller: maps ``(n, 9)`` observations to ``(n, 9)`` controls; None for scenario rows.
        base: held values (mapping name -> value or a full 18-row).
        observation_noise: uniform half-width(s) of random observation noise, scalar for every
            target input or ``name -> half-width``; drawn anew per call from a generator seeded with
            ``seed`` (reproducible for the same sequence of calls, i.e. the same chunking).
        seed: seed of that noise.

    Returns:
        ``f(X) -> {output: (n,)}``; where ``res.ok`` is False the outputs are NaN (excluded and
        reported by the analyses).
    """
    space = as_space(space)
    names = tuple(space.names)
    row0 = base_row(base, SPACE)
    scen = [(j, SPACE.index(n)) for j, n in enumerate(names) if not n.startswith(NOISE_PREFIX)]
    noise = [(j, TARGET_NAMES.index(n[len(NOISE_PREFIX):])) for j, n in enumerate(names)
             if n.startswith(NOISE_PREFIX)]
    if isinstance(observation_noise, Mapping):
        rand = [(TARGET_NAMES.index(k), float(h)) for k, h in observation_noise.items()]
    elif observation_noise is not None:
        rand = [(k, float(observation_noise)) for k in range(len(TARGET_NAMES))]
    else:
        rand = []
    if (noise or rand) and controller is None:
        raise ValueError("observation noise acts on what a controller sees: pass a controller")
    if any(not (np.isfinite(h) and h >= 0) for _, h in rand):
        raise ValueError(f"observation noise half-widths must be finite and >= 0; got {observation_noise}")
    rng = np.random.default_rng(seed)
    target_cols = [SPACE.index(n) for n in TARGET_NAMES]

    def f(X: np.ndarray) -> dict[str, np.ndarray]:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != len(names):
            raise ValueError(f"inputs must have shape (n, {len(names)}) for {list(names)}; got {X.shape}")
        S = np.repeat(row0[None, :], len(X), axis=0)
        for j, k in scen:
            S[:, k] = X[:, j]
        if controller is None:
            res = sim.run(S)
        else:
            targets = S[:, target_cols]
            obs = None
            if noise or rand:
                obs = targets.copy()
                for j, k in noise:
                    obs[:, k] += X[:, j]
                for k, h in rand:
                    obs[:, k] += rng.uniform(-h, h, len(X))
            res = sim.run(targets, controller=controller, observations=obs)
        out = {}
        ok = getattr(res, "ok", None)
        for name in outputs:
            v = np.asarray(getattr(res, name), dtype=float).reshape(-1).copy()
            if ok is not None:
                v[~np.asarray(ok, dtype=bool)] = np.nan
            out[name] = v
        return out

    return f
