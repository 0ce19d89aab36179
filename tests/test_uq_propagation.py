"""Perturbation (first-order Taylor) and Monte Carlo propagation.

Perturbation is exact for a linear model whatever the step, so those checks are to rounding
(rtol 1e-12). Monte Carlo checks allow ``Z_TOL = 5`` standard errors of the sample statistic, the SE
from theory: sqrt(V / n) for the mean, and sqrt((mu4 - V^2) / n) for the sample variance (mu4 the
fourth central moment, 3 V^2 for a normal output).
"""

from __future__ import annotations

import numpy as np
import pytest

import uq
from uq.functions import linear
from warpnet.params import SPACE

Z_TOL = 5.0
NAMES = ("X_D", "Y_D", "Z_D")
IDX = [SPACE.index(n) for n in NAMES]
C = np.array([0.3, -1.2, 0.05])


class Recorder:
    """A linear evaluator on full scenario rows that records its calls."""

    def __init__(self, c0: float = 2.0):
        self.shapes: list[tuple[int, ...]] = []
        self.X: list[np.ndarray] = []
        self.c0 = c0

    def __call__(self, X):
        self.shapes.append(X.shape)
        self.X.append(X.copy())
        y = linear(X[:, IDX], C, self.c0)
        return {"lin": y, "sq": y**2}


@pytest.mark.parametrize("scheme,rows", [("forward", 4), ("central", 7)])
def test_perturbation_linear_exact_one_batch(scheme, rows):
    f = Recorder()
    sig = np.array([2.77, 2.77, 1.5])
    nominal = {"X_D": 1.0, "Y_D": -2.0, "Z_D": -45.0}
    res = uq.perturbation(f, nominal, sig, delta=0.37, scheme=scheme)
    assert f.shapes == [(rows, 18)]  # 1 + p or 1 + 2p runs, one call
    x0 = np.array([1.0, -2.0, -45.0])
    assert res.mean["lin"] == pytest.approx(2.0 + C @ x0, rel=1e-12)
    assert res.variance["lin"] == pytest.approx(np.sum(C**2 * sig**2), rel=1e-12)
    np.testing.assert_allclose(res.gradient["lin"], C, rtol=1e-10)
    held = [j for j in range(18) if j not in IDX]
    np.testing.assert_array_equal(f.X[0][:, held], np.broadcast_to(SPACE.mean[held], (rows, 15)))
    assert res.n_runs == rows


def test_forward_vs_central_on_a_quadratic():
    """y = x^2: forward differences give 2 x0 + delta, central differences 2 x0 exactly."""

    def sq(X):
        return X[:, 0] ** 2

    fw = uq.perturbation(sq, [1.5], [0.1], delta=0.5, space=uq.Box(["x"], -5, 5), full_space=None)
    ce = uq.perturbation(sq, [1.5], [0.1], delta=0.5, scheme="central", space=uq.Box(["x"], -5, 5),
                         full_space=None)
    assert fw.gradient["y"][0] == pytest.approx(3.5, rel=1e-12)
    assert ce.gradient["y"][0] == pytest.approx(3.0, rel=1e-12)
    assert ce.variance["y"] == pytest.approx((3.0 * 0.1) ** 2, rel=1e-12)


def test_perturbation_transform_and_errors():
    f = Recorder(c0=10.0)
    res = uq.perturbation(f, None, {"X_D": 1.0, "Y_D": 1.0, "Z_D": 1.0}, delta=1e-3,
                          transforms={"log_lin": ("lin", np.log)})
    x0 = SPACE.mean[IDX]  # default nominal: the means
    y0 = 10.0 + C @ x0
    np.testing.assert_allclose(res.gradient["log_lin"], C / y0, rtol=1e-3)  # d log y = dy / y (step 1e-3)
    with pytest.raises(ValueError, match="not finite at run"):
        uq.perturbation(lambda X: np.where(X[:, 1] > 0, np.nan, 1.0), None, 1.0, space=list(NAMES))
    with pytest.raises(ValueError, match="sigmas must be >= 0"):
        uq.perturbation(f, None, -1.0, space=list(NAMES))
    with pytest.raises(ValueError, match="non-zero"):
        uq.perturbation(f, None, 1.0, delta=0.0, space=list(NAMES))
    with pytest.raises(ValueError, match="shape"):
        uq.perturbation(f, [1.0, 2.0], 1.0, space=list(NAMES))
    with pytest.raises(ValueError, match="scheme"):
        uq.perturbation(f, None, 1.0, scheme="backward", space=list(NAMES))
    with pytest.raises(ValueError, match="say which inputs"):
        uq.perturbation(f, None, 1.0)


def test_monte_carlo_linear_normal():
    f = Recorder()
    sig = np.array([2.77, 2.77, 2.77])
    n = 4000
    res = uq.monte_carlo(f, None, {k: uq.Normal(s) for k, s in zip(NAMES, sig, strict=True)}, n=n, seed=3)
    assert f.shapes == [(n, 18)]  # one batch
    V = float(np.sum(C**2 * sig**2))
    mu = 2.0 + C @ SPACE.mean[IDX]
    o = res.outputs["lin"]
    assert abs(o.mean - mu) < Z_TOL * np.sqrt(V / n)
    assert abs(o.variance - V) < Z_TOL * V * np.sqrt(2 / (n - 1))  # normal output: mu4 = 3 V^2
    assert o.n_used == n and o.n_excluded == 0 and o.hist_counts.sum() == n
    qs = list(o.quantiles.values())
    assert qs == sorted(qs)
    # the perturbation method agrees with MC on a linear model
    pert = uq.perturbation(f, None, sig, space=list(NAMES))
    assert abs(pert.variance["lin"] - o.variance) < Z_TOL * V * np.sqrt(2 / (n - 1))
    again = uq.monte_carlo(Recorder(), None, uq.Normal(2.77), n=n, seed=3, space=list(NAMES))
    np.testing.assert_array_equal(again.X, res.X)  # seeded


def test_monte_carlo_uniform_variance():
    """Sum of independent c_i U[-h_i, h_i]: V = sum c^2 h^2 / 3,
    mu4 = sum c^4 h^4 / 5 + 6 sum_{i<j} v_i v_j."""
    h = np.array([4.8, 4.8, 3.0])
    n = 4000
    res = uq.monte_carlo(Recorder(), None, [uq.Uniform(x) for x in h], n=n, seed=8, space=list(NAMES))
    v = C**2 * h**2 / 3
    V = v.sum()
    mu4 = np.sum(C**4 * h**4 / 5) + 6 * sum(v[i] * v[j] for i in range(3) for j in range(i + 1, 3))
    assert abs(res.outputs["lin"].variance - V) < Z_TOL * np.sqrt((mu4 - V**2) / n)
    U = res.X[:, IDX] - SPACE.mean[IDX]
    assert np.all(np.abs(U) <= h)


def test_monte_carlo_truncation_and_exclusions():
    res = uq.monte_carlo(Recorder(), {"X_D": 8.0}, {"X_D": ("normal", 3.0)}, n=2000, seed=1, truncate=True)
    x = res.X[:, SPACE.index("X_D")]
    assert x.max() <= 9.0 and x.min() >= -9.0
    with pytest.raises(ValueError, match="leaves the bounds"):
        uq.monte_carlo(Recorder(), {"X_D": 8.0}, {"X_D": ("uniform", 3.0)}, n=10, truncate=True)

    def sometimes_nan(X):
        y = X[:, 0].copy()
        y[X[:, 0] > 1.0] = np.nan
        return y

    with pytest.warns(UserWarning, match="excluded"):
        r = uq.monte_carlo(sometimes_nan, [0.0], uq.Normal(1.0), n=500, seed=2, space=uq.Box(["x"], -9, 9),
                           full_space=None)
    o = r.outputs["y"]
    assert o.n_excluded == int(np.sum(r.X[:, 0] > 1.0)) > 0 and o.n_used + o.n_excluded == 500
    np.testing.assert_array_equal(o.excluded_rows, np.flatnonzero(r.X[:, 0] > 1.0))
    assert np.isfinite(o.mean) and np.isfinite(o.variance)
    with pytest.raises(ValueError, match="n >= 2"):
        uq.monte_carlo(Recorder(), None, uq.Normal(1.0), n=1, space=list(NAMES))
    with pytest.raises(TypeError, match="Normal"):
        uq.monte_carlo(Recorder(), None, "gauss", n=10, space=list(NAMES))
    with pytest.raises(ValueError, match="missing"):
        uq.monte_carlo(Recorder(), None, {"X_D": uq.Normal(1.0)}, n=10, space=list(NAMES))


def test_json_round_trips(tmp_path):
    f = Recorder()
    pert = uq.perturbation(f, None, 2.77, space=list(NAMES))
    back = uq.load(pert.to_json(tmp_path / "p.json"))
    assert back.mean == pert.mean and back.variance == pert.variance and back.scheme == "forward"
    np.testing.assert_array_equal(back.gradient["lin"], pert.gradient["lin"])
    mc = uq.monte_carlo(f, None, uq.Normal(2.77), n=100, seed=0, space=list(NAMES))
    mback = uq.load(mc.to_json(tmp_path / "m.json"))
    assert mback.outputs["lin"].mean == mc.outputs["lin"].mean
    assert mback.outputs["sq"].quantiles == mc.outputs["sq"].quantiles
    np.testing.assert_array_equal(mback.outputs["sq"].hist_counts, mc.outputs["sq"].hist_counts)
