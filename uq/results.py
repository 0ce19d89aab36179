"""Result files: JSON for indices and summaries, NPZ for designs, outputs and finished chunks.

Layout of a study directory (written in this order, each file as soon as it is complete)::

    design.npz        the design (inputs, full matrix, config) before any evaluation
    chunks/           chunk_000000.npz ... one per finished chunk of rows (resume skips them)
    outputs.npz       every output over every row, once all chunks are done
    <study>.json      indices / moments, intervals, sample sizes, seeds, config, timings
    *.png             plots

Every file is written to a temporary name and renamed, so an interrupted write leaves no torn file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

__all__ = ["to_jsonable", "write_json", "read_json", "save_npz", "load_npz", "save_outputs", "load_outputs",
           "fingerprint", "ChunkStore", "load"]

_OUT = "y__"  # key prefix of outputs inside NPZ files


def to_jsonable(obj):
    """Arrays to lists, NumPy scalars to Python, NaN/inf to None (JSON has no NaN)."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def _atomic(path: Path, write) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)
    return path


def write_json(path: str | Path, obj) -> Path:
    """Write ``obj`` as indented JSON (atomically)."""
    text = json.dumps(to_jsonable(obj), indent=1, allow_nan=False)
    return _atomic(Path(path), lambda p: p.write_text(text + "\n"))


def read_json(path: str | Path) -> dict:
    return json.loads(Path(path).read_text())


def save_npz(path: str | Path, **arrays) -> Path:
    """Write arrays (and JSON-able metadata under ``meta``) to an NPZ file atomically."""
    if "meta" in arrays:
        arrays["meta"] = np.array(json.dumps(to_jsonable(arrays["meta"])))

    def write(p: Path) -> None:
        with open(p, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return _atomic(Path(path), write)


def load_npz(path: str | Path) -> dict:
    """Arrays of an NPZ file as a dict (``meta`` decoded from JSON)."""
    with np.load(Path(path), allow_pickle=False) as z:
        out = {k: z[k] for k in z.files}
    if "meta" in out:
        out["meta"] = json.loads(str(out["meta"]))
    return out


def save_outputs(path: str | Path, outputs: Mapping[str, np.ndarray], **extra) -> Path:
    """Outputs ``name -> (n,)`` (plus extra arrays such as the inputs) to NPZ."""
    return save_npz(path, **{_OUT + k: np.asarray(v) for k, v in outputs.items()}, **extra)


def load_outputs(path: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """``(outputs, other arrays)`` from a file written by :func:`save_outputs`."""
    z = load_npz(path)
    outs = {k[len(_OUT):]: v for k, v in z.items() if k.startswith(_OUT)}
    return outs, {k: v for k, v in z.items() if not k.startswith(_OUT)}


def fingerprint(X: np.ndarray, chunk_size: int) -> str:
    """Identity of a chunked evaluation: the exact input matrix and the chunking."""
    X = np.ascontiguousarray(X, dtype=float)
    h = hashlib.sha1(X.tobytes())
    h.update(repr((X.shape, int(chunk_size))).encode())
    return h.hexdigest()


class ChunkStore:
    """Finished chunks of a row-chunked evaluation, one NPZ per chunk, for resuming.

    Args:
        directory: where the chunk files live.
        X: the full input matrix being evaluated.
        chunk_size: rows per chunk.
    """

    def __init__(self, directory: str | Path, X: np.ndarray, chunk_size: int):
        self.dir = Path(directory)
        self.n = len(X)
        self.chunk_size = int(chunk_size)
        self.key = fingerprint(X, chunk_size)

    @property
    def n_chunks(self) -> int:
        return -(-self.n // self.chunk_size)

    def rows(self, k: int) -> slice:
        return slice(k * self.chunk_size, min((k + 1) * self.chunk_size, self.n))

    def path(self, k: int) -> Path:
        return self.dir / f"chunk_{k:06d}.npz"

    def load(self, k: int) -> dict[str, np.ndarray] | None:
        """The outputs of chunk k, or None when it is not finished."""
        p = self.path(k)
        if not p.exists():
            return None
        outs, extra = load_outputs(p)
        if str(extra.get("key")) != self.key:
            raise ValueError(f"{p} belongs to a different design or chunking; remove {self.dir} "
                             "or use another output directory")
        return outs

    def save(self, k: int, outputs: Mapping[str, np.ndarray]) -> None:
        r = self.rows(k)
        save_outputs(self.path(k), outputs, key=np.array(self.key), start=np.array(r.start),
                     stop=np.array(r.stop))


def load(path: str | Path):
    """Re-load a result written by ``to_json``: a SobolResult, PerturbationResult or MCResult."""
    d = read_json(path)
    kind = d.get("kind")
    if kind == "sobol":
        from .estimators import SobolResult
        return SobolResult.from_dict(d)
    if kind == "perturbation":
        from .perturbation import PerturbationResult
        return PerturbationResult.from_dict(d)
    if kind == "montecarlo":
        from .montecarlo import MCResult
        return MCResult.from_dict(d)
    raise ValueError(f"{path}: unknown result kind {kind!r}")
