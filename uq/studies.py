"""The paper's case studies (MODEL.md section 10) against a warpnet simulator or any evaluator.

Each study takes ``sim``: an object with ``run`` like ``warpnet.Simulator`` (wrapped by
:func:`uq.simulator_evaluator`), or a plain evaluator called on the design's matrix (a surrogate).
With ``out`` set, results are written as they complete (see :mod:`uq.results`): the design before any
evaluation, every finished chunk of rows, the outputs, the JSON, then the plots. ``resume=True``
continues an interrupted study in the same directory, evaluating only the chunks not yet saved.

Until a trained policy exists the Active-Control studies run with whatever controller is passed in
(for example ``warpnet.FixedControl()``).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from warpnet.params import SPACE, TARGET_NAMES

from .designs import SaltelliDesign, base_row, noise_box
from .estimators import SobolResult, analyze_sobol
from .evaluators import LOG1P_CQI, Transforms, evaluate, simulator_evaluator
from .montecarlo import MCResult, Normal, mc_design, mc_result
from .perturbation import PerturbationResult, perturbation
from .plotjobs import PlotJobs, workers_for
from .results import load_npz, read_json, save_npz, save_outputs, to_jsonable, write_json

__all__ = ["StudyResult", "run_sobol_study", "fixed_control_sobol", "active_control_sobol",
           "active_noise_sobol", "all_inputs_sobol", "perturbation_vs_mc", "load_study", "POSITION",
           "STUDIES"]

POSITION = ("X_D", "Y_D", "Z_D")
DEFAULT = "default"  # transforms: log(1 + CQI) when the outputs include cqi


@dataclass
class StudyResult:
    """What a study produced: its name, the result object(s), the raw outputs, the files written and
    wall-clock timings (seconds)."""

    name: str
    result: SobolResult | dict
    outputs: dict[str, np.ndarray]
    files: dict[str, Path] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)


class _Counter:
    """Wraps an evaluator and counts the rows it evaluated (resume reports it)."""

    def __init__(self, f):
        self.f, self.rows, self.calls = f, 0, 0

    def __call__(self, X):
        y = self.f(X)
        self.rows += len(X)
        self.calls += 1
        return y


def _transforms(transforms, outputs: Sequence[str]) -> Transforms | None:
    if isinstance(transforms, str) and transforms == DEFAULT:
        return dict(LOG1P_CQI) if "cqi" in outputs else None
    return transforms


def _evaluator(sim, space, *, controller=None, outputs=("cqi", "fuel"), base=None):
    if hasattr(sim, "run"):
        return simulator_evaluator(sim, space, outputs=outputs, controller=controller, base=base)
    if callable(sim):
        if controller is not None:
            raise TypeError("a plain evaluator cannot take a controller; pass a simulator with .run")
        return sim
    raise TypeError(f"sim must have a .run method or be a batched evaluator; got {type(sim).__name__}")


def _prepare(out: Path, files: Sequence[str], resume: bool) -> None:
    existing = [f for f in files if (out / f).exists()]
    if existing and not resume:
        raise FileExistsError(f"{out} already holds {existing}: pass resume=True (CLI --resume) to continue "
                              "that study, or choose another output directory")


def _check_same(stored: Mapping, now: Mapping, path: Path) -> None:
    a, b = to_jsonable(dict(stored)), to_jsonable(dict(now))
    diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    if diff:
        raise ValueError(f"cannot resume: {path} was written with different settings {diff}; "
                         "use the same settings or another output directory")


def _plot_jobs(plots: bool, out, n_plots: int):
    """The study's plot workers (:mod:`uq.plotjobs`), started before its rows are evaluated so that
    they import matplotlib meanwhile; a null context where nothing is plotted."""
    if plots and out is not None:
        return PlotJobs(workers_for(n_plots))
    return contextlib.nullcontext()


def _run_rows(evaluator, X: np.ndarray, out: Path | None, tag: str, meta: dict, chunk_size: int | None,
              resume: bool, progress: bool, extra: Mapping[str, np.ndarray]) -> tuple[dict, dict, dict]:
    """Design file, chunked evaluation with checkpoints, outputs file. Returns (outputs, files, info)."""
    files: dict[str, Path] = {}
    counter = _Counter(evaluator)
    if out is not None:
        dpath = out / f"{tag}design.npz"
        if dpath.exists():
            stored = load_npz(dpath)["meta"]
            _check_same({k: v for k, v in stored.items() if k != "chunk_size"},
                        {k: v for k, v in meta.items() if k != "chunk_size"}, dpath)
            chunk_size = stored.get("chunk_size")  # keep the chunking of the first run
        else:
            save_npz(dpath, X=X, meta={**meta, "chunk_size": chunk_size}, **extra)
        files["design"] = dpath
    t0 = time.perf_counter()
    outs = evaluate(counter, X, chunk_size=chunk_size, progress=progress,
                    checkpoint=None if out is None else out / f"{tag}chunks")
    t_eval = time.perf_counter() - t0
    if out is not None:
        files["outputs"] = save_outputs(out / f"{tag}outputs.npz", outs, X=X)
    info = {"evaluate_s": t_eval, "rows_evaluated_this_run": counter.rows, "calls_this_run": counter.calls,
            "rows": len(X), "chunk_size": chunk_size}
    return outs, files, info


def run_sobol_study(name: str, evaluator, design: SaltelliDesign, *, out: str | Path | None = None,
                    resume: bool = False, chunk_size: int | None = None, n_boot: int = 1000,
                    conf_level: float = 0.95, boot_seed: int | None = 0, transforms: Transforms | None = None,
                    progress: bool = False, plots: bool = True, config: Mapping | None = None) -> StudyResult:
    """Evaluate a Saltelli design (chunked, resumable), analyse it and write every file.

    Args:
        name: study name (recorded).
        evaluator: batched model taking ``design.X``.
        design: the design.
        out: output directory (None: nothing written).
        resume: continue a study already in ``out``.
        chunk_size: rows per evaluator call (None: the whole design in one call).
        n_boot, conf_level, boot_seed: bootstrap settings.
        transforms: extra outputs (e.g. :data:`uq.LOG1P_CQI`).
        progress: tqdm bar over chunks.
        plots: write PNG plots.
        config: extra settings recorded in the JSON.
    """
    t_start = time.perf_counter()
    out = None if out is None else Path(out)
    if out is not None:
        _prepare(out, ["design.npz", "sobol.json"], resume)
    cfg = {"study": name, **dict(config or {})}
    meta = {"study": name, "design": design.config(), "config": cfg}
    # the Sobol chart and a scatter per output; the outputs are known only after the evaluation: two
    # and the transforms' assumed
    with _plot_jobs(plots, out, 1 + 2 + len(transforms or {})) as pj:
        outs, files, info = _run_rows(evaluator, design.X, out, "", meta, chunk_size, resume, progress,
                                      {"X_sub": design.X_sub})
        t0 = time.perf_counter()
        res = analyze_sobol(design, outs, n_boot=n_boot, conf_level=conf_level, seed=boot_seed,
                            transforms=transforms, config=cfg)
        info["analyse_s"] = time.perf_counter() - t0
        outs = res.data
        info["total_s"] = time.perf_counter() - t_start  # up to the JSON; plots come after
        res.config["timings"] = to_jsonable(info)
        if out is not None:
            files["json"] = res.to_json(out / "sobol.json")
        if pj is not None:
            jobs = [("plot_sobol", (res,), out / "sobol.png", {})]
            jobs += [("plot_scatter", (design.X_sub, design.names, outs), out / f"scatter_{k}.png",
                      {"output": k}) for k in outs]
            paths = pj.draw(jobs)
            files["sobol_png"] = paths[0]
            files.update({f"scatter_{k}_png": pth for k, pth in zip(outs, paths[1:], strict=True)})
    return StudyResult(name=name, result=res, outputs=outs, files=files, timings=info)


def _common(seed, out, resume, chunk_size, n_boot, conf_level, progress, plots):
    return {"out": out, "resume": resume, "chunk_size": chunk_size, "n_boot": n_boot,
            "conf_level": conf_level, "boot_seed": seed, "progress": progress, "plots": plots}


def fixed_control_sobol(sim, M: int = 500, *, names: Sequence[str] = POSITION, sampler: str = "random",
                        seed: int = 0, base=None, outputs: Sequence[str] = ("cqi", "fuel"),
                        transforms=DEFAULT, out=None, resume: bool = False, chunk_size: int | None = None,
                        n_boot: int = 1000, conf_level: float = 0.95, progress: bool = False,
                        plots: bool = True) -> StudyResult:
    """Fixed-Control Net: Sobol over the target position (paper: M = 500, 2,500 runs), every other
    input at its mean (controls psi = 0, theta = 45 deg, F = 8.5 N)."""
    design = SaltelliDesign(list(names), M, sampler=sampler, seed=seed, base=base)
    ev = _evaluator(sim, SPACE, outputs=outputs)
    return run_sobol_study("fixed_control", ev, design, transforms=_transforms(transforms, outputs),
                           config={"outputs": list(outputs), "controller": "fixed (controls at their means)"},
                           **_common(seed, out, resume, chunk_size, n_boot, conf_level, progress, plots))


def active_control_sobol(sim, controller=None, M: int = 500, *, names: Sequence[str] = POSITION,
                         sampler: str = "random", seed: int = 0, base=None,
                         outputs: Sequence[str] = ("cqi", "fuel"), transforms=DEFAULT, out=None,
                         resume: bool = False, chunk_size: int | None = None,
                         n_boot: int = 1000, conf_level: float = 0.95, progress: bool = False,
                         plots: bool = True) -> StudyResult:
    """Active-Control Net: Sobol over the target position with the controls chosen by ``controller``
    from the (noise-free) target state."""
    if controller is None and hasattr(sim, "run"):
        raise ValueError("the Active-Control study needs a controller (a trained policy, or e.g. "
                         "warpnet.FixedControl() until one exists)")
    design = SaltelliDesign(list(names), M, sampler=sampler, seed=seed, base=base)
    ev = _evaluator(sim, SPACE, controller=controller, outputs=outputs)
    return run_sobol_study("active_control", ev, design, transforms=_transforms(transforms, outputs),
                           config={"outputs": list(outputs), "controller": _describe(controller)},
                           **_common(seed, out, resume, chunk_size, n_boot, conf_level, progress, plots))


def active_noise_sobol(sim, controller=None, M: int = 500, *, noise_halfwidth: float = 4.8,
                       names: Sequence[str] = POSITION, sampler: str = "random", seed: int = 0, base=None,
                       outputs: Sequence[str] = ("cqi", "fuel"), transforms=DEFAULT, out=None,
                       resume: bool = False, chunk_size: int | None = None, n_boot: int = 1000,
                       conf_level: float = 0.95, progress: bool = False, plots: bool = True) -> StudyResult:
    """Active-Control with perception noise: the true target at ``base`` (default the mean position,
    every target input at its mean); the design varies the observation noise
    ``U[-h, h]`` on each named position coordinate; the indices are with respect to the noise.

    With a plain evaluator ``sim`` is called on the ``(n, 3)`` noise matrix itself."""
    if controller is None and hasattr(sim, "run"):
        raise ValueError("the perception-noise study needs a controller (the policy that sees the noise)")
    box = noise_box(names, noise_halfwidth)
    design = SaltelliDesign(box, M, sampler=sampler, seed=seed, full_space=None)
    ev = (simulator_evaluator(sim, box, outputs=outputs, controller=controller, base=base)
          if hasattr(sim, "run") else _evaluator(sim, box))
    return run_sobol_study("active_noise", ev, design, transforms=_transforms(transforms, outputs),
                           config={"outputs": list(outputs), "controller": _describe(controller),
                                   "noise_halfwidth": noise_halfwidth,
                                   "true_target": dict(zip(TARGET_NAMES, base_row(base, SPACE)[:9].tolist(),
                                                           strict=True))},
                           **_common(seed, out, resume, chunk_size, n_boot, conf_level, progress, plots))


def all_inputs_sobol(sim, M: int = 4000, *, sampler: str = "random", seed: int = 0,
                     outputs: Sequence[str] = ("cqi", "fuel"), transforms=DEFAULT, out=None,
                     resume: bool = False, chunk_size: int | None = None, n_boot: int = 1000,
                     conf_level: float = 0.95, progress: bool = False, plots: bool = True) -> StudyResult:
    """Sobol over all 18 inputs (the paper ran it on the surrogate with M = 4,000: 80,000 runs)."""
    design = SaltelliDesign(None, M, sampler=sampler, seed=seed)
    ev = _evaluator(sim, SPACE, outputs=outputs)
    return run_sobol_study("all_inputs", ev, design, transforms=_transforms(transforms, outputs),
                           config={"outputs": list(outputs)},
                           **_common(seed, out, resume, chunk_size, n_boot, conf_level, progress, plots))


def perturbation_vs_mc(sim, controller=None, *, names: Sequence[str] = POSITION, nominal=None,
                       sigma: float | Sequence[float] = 2.77, delta: float | Sequence[float] = 1.0,
                       scheme: str = "forward", n_mc: int = 1000, seed: int = 0, truncate: bool = True,
                       base=None, outputs: Sequence[str] = ("cqi", "fuel"), transforms=DEFAULT, out=None,
                       resume: bool = False, chunk_size: int | None = None, progress: bool = False,
                       plots: bool = True) -> StudyResult:
    """First-order perturbation (1 + p runs, forward differences, delta = 1 m as the paper) against
    an n_mc-sample Monte Carlo with independent normal inputs of the same sigma (2.77 m).

    Monte Carlo normals are truncated to the input bounds by default (``truncate``) so that every
    draw is a valid scenario; at sigma = 2.77 m about 0.1 % of the mass of each of X_D, Y_D lies
    beyond +-9 m. Writes ``perturbation.json``, ``mc_design.npz``, ``mc_chunks/``, ``mc_outputs.npz``,
    ``montecarlo.json``, ``perturbation_vs_mc.json`` (the comparison) and ``perturbation_vs_mc.png``.
    """
    t_start = time.perf_counter()
    out = None if out is None else Path(out)
    tr = _transforms(transforms, outputs)
    ev = _evaluator(sim, SPACE, controller=controller, outputs=outputs, base=base)
    names = tuple(names)
    files: dict[str, Path] = {}
    if out is not None:
        _prepare(out, ["perturbation.json", "mc_design.npz", "perturbation_vs_mc.json"], resume)
    with _plot_jobs(plots, out, 1) as pj:
        sig = np.broadcast_to(np.asarray(sigma, float), (len(names),))
        ppath = None if out is None else out / "perturbation.json"
        t0 = time.perf_counter()
        request = to_jsonable({"inputs": list(names), "nominal": nominal, "sigma": sig, "delta": delta,
                               "scheme": scheme, "controller": _describe(controller),
                               "base": _base_dict(base), "outputs": list(outputs)})
        if ppath is not None and ppath.exists():
            pert = PerturbationResult.load(ppath)
            _check_same(pert.config.get("request", {}), request, ppath)
        else:
            pert = perturbation(ev, nominal, sig, delta, scheme, space=list(names), base=base, transforms=tr)
            pert.config["request"] = request
            if ppath is not None:
                files["perturbation"] = pert.to_json(ppath)
        t_pert = time.perf_counter() - t0
        d = mc_design(nominal, [Normal(s) for s in sig], n_mc, seed, space=list(names), base=base,
                      truncate=truncate)
        meta = {"study": "perturbation_vs_mc", "mc": d.config(), "controller": _describe(controller),
                "base": _base_dict(base)}
        outs, f2, info = _run_rows(ev, d.X, out, "mc_", meta, chunk_size, resume, progress, {"U": d.U})
        files.update(f2)
        mc = mc_result(d, outs, transforms=tr, config={"controller": _describe(controller)})
        comp = {k: {"perturbation_mean": pert.mean[k], "mc_mean": mc.outputs[k].mean,
                    "mc_se_mean": mc.outputs[k].se_mean, "perturbation_variance": pert.variance[k],
                    "mc_variance": mc.outputs[k].variance,
                    "variance_ratio": (pert.variance[k] / mc.outputs[k].variance
                                       if mc.outputs[k].variance > 0 else None),
                    "mc_n_used": mc.outputs[k].n_used}
                for k in pert.mean if k in mc.outputs}
        info.update({"perturbation_s": t_pert, "perturbation_runs": pert.n_runs})
        summary = {"kind": "perturbation_vs_mc", "inputs": list(names), "sigma": sig, "delta": pert.delta,
                   "scheme": scheme, "n_mc": n_mc, "seed": seed, "truncate": truncate, "comparison": comp,
                   "timings": info}
        if out is not None:
            files["montecarlo"] = mc.to_json(out / "montecarlo.json")
            files["json"] = write_json(out / "perturbation_vs_mc.json", summary)
        if pj is not None:
            job = ("plot_perturbation_vs_mc", (pert, mc), out / "perturbation_vs_mc.png", {})
            files["png"] = pj.draw([job])[0]
    info["total_s"] = time.perf_counter() - t_start
    return StudyResult(name="perturbation_vs_mc", result={"perturbation": pert, "montecarlo": mc,
                                                          "comparison": comp}, outputs=outs, files=files,
                       timings=info)


def _describe(controller) -> str | None:
    if controller is None:
        return None
    return getattr(controller, "name", None) or type(controller).__name__


def _base_dict(base) -> dict | None:
    if base is None:
        return None
    if isinstance(base, Mapping):
        return {k: float(v) for k, v in base.items()}
    return dict(zip(SPACE.names, np.asarray(base, float).tolist(), strict=True))


STUDIES = {
    "fixed-control": fixed_control_sobol,
    "active-control": active_control_sobol,
    "active-noise": active_noise_sobol,
    "all-inputs": all_inputs_sobol,
    "perturbation-vs-mc": perturbation_vs_mc,
}
"""CLI names of the studies."""


def load_study(out: str | Path) -> SobolResult | MCResult | dict:
    """Re-load the main JSON result of a study directory."""
    out = Path(out)
    if (out / "sobol.json").exists():
        return SobolResult.load(out / "sobol.json")
    if (out / "perturbation_vs_mc.json").exists():
        return read_json(out / "perturbation_vs_mc.json")
    raise FileNotFoundError(f"{out} holds no finished study result")
