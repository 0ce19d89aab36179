"""Uncertainty quantification for batched models: Saltelli designs and Sobol' indices, first-order
perturbation and Monte Carlo propagation, the paper's case studies, result files and plots.

Every method takes an evaluator ``f(X) -> Y`` that evaluates a whole ``(n, d)`` input matrix in one
call (the warpnet simulator, a surrogate, an analytic function). See ``docs/uq.md``.

Example::

    import uq
    from uq.functions import ishigami, ishigami_space
    design = uq.SaltelliDesign(ishigami_space(), M=4096, sampler="sobol", seed=1, full_space=None)
    res = uq.sobol(ishigami, design)
    print(res.summary())
"""

from .designs import NOISE_PREFIX, SAMPLERS, Box, SaltelliDesign, embed, noise_box
from .estimators import (
                         FIRST_ESTIMATORS,
                         TOTAL_ESTIMATORS,
                         OutputIndices,
                         SobolResult,
                         analyze_sobol,
                         sobol,
                         sobol_moments,
)
from .evaluators import LOG1P_CQI, apply_transforms, evaluate, normalize_outputs, simulator_evaluator
from .montecarlo import MCDesign, MCResult, Normal, Uniform, mc_design, mc_result, monte_carlo
from .perturbation import PerturbationResult, analyze_perturbation, perturbation, perturbation_points
from .results import load
from .studies import (
                         STUDIES,
                         StudyResult,
                         active_control_sobol,
                         active_noise_sobol,
                         all_inputs_sobol,
                         fixed_control_sobol,
                         load_study,
                         perturbation_vs_mc,
                         run_sobol_study,
)

__all__ = [
    # designs
    "SaltelliDesign", "Box", "noise_box", "embed", "SAMPLERS", "NOISE_PREFIX",
    # evaluation
    "evaluate", "normalize_outputs", "apply_transforms", "simulator_evaluator", "LOG1P_CQI",
    # Sobol
    "sobol", "analyze_sobol", "sobol_moments", "SobolResult", "OutputIndices", "FIRST_ESTIMATORS",
    "TOTAL_ESTIMATORS",
    # perturbation and Monte Carlo
    "perturbation", "perturbation_points", "analyze_perturbation", "PerturbationResult",
    "monte_carlo", "mc_design", "mc_result", "MCDesign", "MCResult", "Normal", "Uniform",
    # studies and files
    "fixed_control_sobol", "active_control_sobol", "active_noise_sobol", "all_inputs_sobol",
    "perturbation_vs_mc", "run_sobol_study", "StudyResult", "STUDIES", "load", "load_study",
    # plots (imported on first use: matplotlib is not loaded by ``import uq``)
    "plot_sobol", "plot_scatter", "plot_perturbation_vs_mc",
]

_PLOTS = ("plot_sobol", "plot_scatter", "plot_perturbation_vs_mc")


def __getattr__(name: str):
    if name in _PLOTS:
        from . import plots

        return getattr(plots, name)
    raise AttributeError(f"module 'uq' has no attribute {name!r}")
