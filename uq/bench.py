"""Overhead of the UQ machinery against the evaluation itself (analytic functions, CPU).

``python -c "from uq.bench import overhead; print(overhead())"``
"""

from __future__ import annotations

import time

import numpy as np

from .designs import SaltelliDesign
from .estimators import analyze_sobol
from .functions import g_function, g_space, ishigami, ishigami_space

__all__ = ["overhead"]


def _time(f):
    t = time.perf_counter()
    out = f()
    return out, time.perf_counter() - t


def overhead(n_rows: int = 20000, n_boot: int = 1000, sampler: str = "random", seed: int = 0) -> dict:
    """Seconds for design, evaluation and analysis (all estimators + joint bootstrap) of a Saltelli design
    of about ``n_rows`` rows, for Ishigami (p = 3, M = n_rows / 5) and an 18-input G function
    (p = 18, M = n_rows / 20, the all-inputs study's shape).

    Returns:
        ``{case: {"M", "rows", "design_s", "evaluate_s", "analyse_s", "analyse_no_boot_s"}}``.
    """
    a18 = np.array([0.0, 0.5, 1, 2, 4, 8, 9, 12, 20, 30, 40, 50, 60, 70, 80, 90, 97, 99.0])
    cases = {"ishigami_p3": (ishigami_space(), ishigami),
             "gfunction_p18": (g_space(18), lambda X: g_function(X, a18))}
    res = {}
    for name, (space, f) in cases.items():
        M = max(2, n_rows // (space.dim + 2))
        if sampler == "sobol":
            M = 1 << int(np.log2(M))
        d, t_design = _time(lambda space=space, M=M: SaltelliDesign(space, M, sampler=sampler, seed=seed,
                                                                    full_space=None))
        y, t_eval = _time(lambda d=d, f=f: f(d.X))
        _, t_nb = _time(lambda d=d, y=y: analyze_sobol(d, y, n_boot=0))
        _, t_an = _time(lambda d=d, y=y: analyze_sobol(d, y, n_boot=n_boot, seed=seed))
        res[name] = {"M": M, "rows": d.n, "n_boot": n_boot, "design_s": t_design, "evaluate_s": t_eval,
                     "analyse_s": t_an, "analyse_no_boot_s": t_nb}
    return res


if __name__ == "__main__":
    import json

    print(json.dumps(overhead(), indent=1))
