"""Sobol' estimators on analytic functions with exact indices, SALib parity, centring, bootstrap.

Tolerances: the estimators are asymptotically normal with a standard error (SE) that shrinks as
1 / sqrt(M). Each check takes that SE from the joint bootstrap on the same evaluations (valid for the
i.i.d. "random" sampler, conservative for QMC designs whose true error is smaller) and allows
``Z_TOL = 5`` SE: a correct estimator fails that with probability ~ 6e-7 per index. A second assert
caps the tolerance itself (``MAX_TOL``) so that an inflated SE cannot hide a wrong estimate.
"""

from __future__ import annotations

import numpy as np
import pytest

import uq
from uq.estimators import FIRST_ESTIMATORS, TOTAL_ESTIMATORS, sobol_moments
from uq.functions import g_exact, g_function, g_space, ishigami, ishigami_exact, ishigami_space, linear
from warpnet.params import SPACE

Z_TOL = 5.0  # standard errors allowed (two-sided normal tail ~ 6e-7)
# The least efficient estimator here (the paper's total order) has SE ~ 1.75 / sqrt(M) = 0.019 at
# M = 2^13 on both functions; the cap 0.12 = 5 x 0.024 leaves 25 % margin for the SE estimate.
MAX_TOL = 0.12
M_BIG = 2**13  # 8192 base rows: 40,960 Ishigami rows, evaluated in milliseconds
N_BOOT = 300  # enough for an SE estimate good to ~4 % (relative SE of an SD ~ 1 / sqrt(2 n_boot))


def _check(res: uq.SobolResult, S: np.ndarray, ST: np.ndarray, output: str = "y") -> None:
    o = res.outputs[output]
    for est in FIRST_ESTIMATORS:
        tol = Z_TOL * o.first_se[est]
        assert np.all(tol < MAX_TOL), (est, tol)
        np.testing.assert_array_less(np.abs(o.first[est] - S), tol + 1e-12, err_msg=f"S {est}")
    for est in TOTAL_ESTIMATORS:
        tol = Z_TOL * o.total_se[est]
        assert np.all(tol < MAX_TOL), (est, tol)
        np.testing.assert_array_less(np.abs(o.total[est] - ST), tol + 1e-12, err_msg=f"ST {est}")


@pytest.mark.parametrize("sampler", ["random", "sobol", "lhs"])
def test_ishigami_exact(sampler):
    S, ST, V = ishigami_exact()
    np.testing.assert_allclose(S, [0.3139, 0.4424, 0.0], atol=1e-4)  # the values the issue quotes
    np.testing.assert_allclose(ST, [0.5576, 0.4424, 0.2437], atol=1e-4)
    assert abs(V - 13.8446) < 1e-4
    d = uq.SaltelliDesign(ishigami_space(), M_BIG, sampler=sampler, seed=3, full_space=None)
    res = uq.sobol(ishigami, d, n_boot=N_BOOT, seed=1)
    _check(res, S, ST)
    # variance of y over the 2M rows of A and B: SE = sqrt((m4 - V^2) / (2M)) from the sample kurtosis
    yab = np.concatenate(d.split(ishigami(d.X))[:2])
    se_v = np.sqrt((np.mean((yab - yab.mean()) ** 4) - yab.var() ** 2) / len(yab))
    assert abs(res.outputs["y"].variance - V) < Z_TOL * se_v


def test_g_function_exact():
    a = (78, 12, 0.5, 2, 97, 33)
    S, ST, V = g_exact(a)
    # closed form by hand for the dominant input: V_3 = 1 / (3 * 1.5^2)
    vi = 1 / (3 * (1 + np.array(a, float)) ** 2)
    assert abs(S[2] - vi[2] / (np.prod(1 + vi) - 1)) < 1e-15
    d = uq.SaltelliDesign(g_space(6), M_BIG, sampler="random", seed=5, full_space=None)
    res = uq.sobol(lambda X: g_function(X, a), d, n_boot=N_BOOT, seed=2)
    _check(res, S, ST)


def test_linear_exact_on_scenario_subset():
    names = ("X_D", "Y_D", "Z_D")
    c = np.array([1.0, -2.0, 0.5])
    idx = [SPACE.index(n) for n in names]
    var = np.array([(SPACE.upper[i] - SPACE.lower[i]) ** 2 / 12 for i in idx])
    w = c**2 * var
    exact = w / w.sum()  # S = ST = c_i^2 sigma_i^2 / sum_j c_j^2 sigma_j^2
    d = uq.SaltelliDesign(list(names), M_BIG, seed=7)
    assert d.X.shape == (d.n, 18)
    held = [j for j in range(18) if j not in idx]
    np.testing.assert_array_equal(d.X[:, held], np.broadcast_to(SPACE.mean[held], (d.n, len(held))))
    res = uq.sobol(lambda X: linear(X[:, idx], c, c0=3.0), d, n_boot=N_BOOT, seed=3)
    _check(res, exact, exact)


def test_salib_cross_check_same_evaluations():
    """SALib's A = our B, SALib's B = our A, SALib's AB_i = our C_i (B with column i from A)."""
    salib_sobol = pytest.importorskip("SALib.analyze.sobol")
    d = uq.SaltelliDesign(ishigami_space(), 1000, sampler="random", seed=11, full_space=None)
    y = ishigami(d.X) + 3.0  # an offset, so that the centring conventions must also agree
    yA, yB, yC = d.split(y)
    xA, xB, xC = d.split(d.X)
    for i in range(3):  # the mapping on the inputs: AB_i (SALib) = A_s with column i from B_s
        expect = xB.copy()
        expect[:, i] = xA[:, i]
        np.testing.assert_array_equal(xC[i], expect)
    # SALib's row order per block of N: [A_s, AB_1 .. AB_p, B_s]
    Y = np.column_stack([yB, *yC, yA]).ravel()
    problem = {"num_vars": 3, "names": list(d.names), "bounds": [[-np.pi, np.pi]] * 3}
    ref = salib_sobol.analyze(problem, Y, calc_second_order=False, num_resamples=20, seed=1)
    res = uq.analyze_sobol(d, y, n_boot=0)
    np.testing.assert_allclose(res.S(estimator="saltelli2010"), ref["S1"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.ST(estimator="jansen"), ref["ST"], rtol=0, atol=1e-10)


def test_centring_matters():
    """Ishigami + 100: the uncentred paper formulas difference two terms ~ 100^2 whose sampling noise
    is ~ 100 * sqrt(2 V / M); divided by V that is 100 * sqrt(2 / (M V)) ~ 0.85 at M = 2000, far beyond
    the centred estimator's 5 SE (~ 0.1)."""
    S, ST, _ = ishigami_exact()
    d = uq.SaltelliDesign(ishigami_space(), 2000, sampler="random", seed=21, full_space=None)
    y = ishigami(d.X)
    cen = uq.analyze_sobol(d, y + 100.0, n_boot=N_BOOT, seed=4)
    unc = uq.analyze_sobol(d, y + 100.0, n_boot=0, centre=False)
    o = cen.outputs["y"]
    tol_s, tol_t = Z_TOL * o.first_se["paper"], Z_TOL * o.total_se["paper"]
    assert np.all(np.abs(o.first["paper"] - S) < tol_s) and np.all(np.abs(o.total["paper"] - ST) < tol_t)
    err = np.abs(np.r_[unc.S(estimator="paper") - S, unc.ST(estimator="paper") - ST])
    assert err.max() > 0.3 and err.max() > 3 * max(tol_s.max(), tol_t.max()), err
    # centred, every estimator is invariant to the offset (to rounding)
    base = uq.analyze_sobol(d, y, n_boot=0)
    for est in FIRST_ESTIMATORS:
        np.testing.assert_allclose(cen.S(estimator=est), base.S(estimator=est), atol=1e-9)
    for est in TOTAL_ESTIMATORS:
        np.testing.assert_allclose(cen.ST(estimator=est), base.ST(estimator=est), atol=1e-9)


def test_bootstrap_coverage():
    """90 % intervals at the paper's M = 500 over 40 seeds. Per index the number of covering seeds is
    ~ Binomial(40, q). Percentile intervals undercover slightly at this M (q = 0.875 to 0.895 measured
    over 400 seeds); P(X <= 27 | q = 0.875) = 8e-4, so requiring >= 28 rarely fails a sound interval,
    while an interval covering at q = 0.6 fails it with probability 0.87.
    The pooled rate must also stay below 0.975 (P(Bin(240, 0.9) >= 234) < 1e-6 if independent): an
    interval that always covers is too wide."""
    S, ST, _ = ishigami_exact()
    truth = np.r_[S, ST]
    hits = np.zeros(6, int)
    for seed in range(40):
        d = uq.SaltelliDesign(ishigami_space(), 500, sampler="random", seed=1000 + seed, full_space=None)
        o = uq.sobol(ishigami, d, n_boot=200, conf_level=0.9, seed=seed).outputs["y"]
        ci = np.r_[o.first_ci["saltelli2010"], o.total_ci["jansen"]]
        hits += (ci[:, 0] <= truth) & (truth <= ci[:, 1])
    assert np.all(hits >= 28), hits
    assert hits.sum() / 240 <= 0.975, hits


def test_nonfinite_rows_excluded_and_reported():
    d = uq.SaltelliDesign(ishigami_space(), 200, seed=2, full_space=None)
    y = ishigami(d.X)
    M = d.M
    bad_rows = [3, M + 10, 2 * M + M + 10, 2 * M + 2 * M + 57, 4 * M + 3]  # A[3], B[10], C_2[10], C_3[57]
    y_bad = y.copy()
    y_bad[bad_rows[:3]] = np.nan
    y_bad[bad_rows[3]] = np.inf
    y_bad[bad_rows[4]] = -np.inf  # row 3 of C_3 (block 3 again)
    with pytest.warns(UserWarning, match="blocks excluded"):
        res = uq.analyze_sobol(d, y_bad, n_boot=50)
    o = res.outputs["y"]
    assert o.n_excluded == 3 and o.M == M - 3
    np.testing.assert_array_equal(o.excluded_blocks, [3, 10, 57])
    np.testing.assert_array_equal(o.nonfinite_rows, sorted(bad_rows))
    assert o.notes and "excluded" in o.notes[0]
    for v in (*o.first.values(), *o.total.values(), *o.first_ci.values()):
        assert np.all(np.isfinite(v))
    keep = np.setdiff1d(np.arange(M), [3, 10, 57])
    yA, yB, yC = d.split(y)
    ref = sobol_moments(yA[keep], yB[keep], yC[:, keep])
    np.testing.assert_allclose(o.first["saltelli2010"], ref["S_saltelli2010"][0], rtol=1e-12)
    np.testing.assert_allclose(o.total["jansen"], ref["ST_jansen"][0], rtol=1e-12)


def test_too_few_finite_blocks_is_an_error():
    d = uq.SaltelliDesign(ishigami_space(), 10, seed=2, full_space=None)
    y = np.full(d.n, np.nan)
    y[0] = 1.0
    with pytest.raises(ValueError, match="need at least 2"), pytest.warns(UserWarning):
        uq.analyze_sobol(d, y)


def test_constant_output_reported_not_silent():
    d = uq.SaltelliDesign(ishigami_space(), 50, seed=2, full_space=None)
    with pytest.warns(UserWarning, match="constant"):
        res = uq.analyze_sobol(d, {"flat": np.ones(d.n), "y": ishigami(d.X)}, n_boot=20)
    assert any("variance 0" in n for n in res.outputs["flat"].notes)
    assert np.all(np.isfinite(res.S("y")))


def test_multi_output_and_transforms():
    d = uq.SaltelliDesign(ishigami_space(), 256, seed=4, full_space=None)

    def f(X):
        y = ishigami(X)
        return {"cqi": y, "fuel": 2.0 * X[:, 0] + X[:, 1]}

    with pytest.warns(UserWarning, match="log1p_cqi"):  # log1p of cqi < -1 is NaN: excluded, reported
        res = uq.sobol(f, d, transforms=uq.LOG1P_CQI, n_boot=20)
    assert set(res.outputs) == {"cqi", "fuel", "log1p_cqi"}
    assert res.outputs["cqi"].n_excluded == 0 and res.outputs["log1p_cqi"].n_excluded > 0
    assert np.all(np.isfinite(res.S("log1p_cqi")))
    # one analysis of the (n, k) form equals the per-output analyses
    arr = np.column_stack([f(d.X)["cqi"], f(d.X)["fuel"]])
    res2 = uq.analyze_sobol(d, arr, n_boot=0)
    np.testing.assert_allclose(res2.S("y0"), res.S("cqi"), rtol=1e-12)
    np.testing.assert_allclose(res2.ST("y1"), res.ST("fuel"), rtol=1e-12)


def test_clipped_view_is_separate():
    for seed in range(50):  # x3 has S = 0: at M = 32 about half the designs estimate it below 0
        d = uq.SaltelliDesign(ishigami_space(), 32, seed=seed, full_space=None)
        o = uq.sobol(ishigami, d, n_boot=0).outputs["y"]
        if o.first["saltelli2010"].min() < 0:
            break
    assert o.first["saltelli2010"].min() < 0
    clipped = o.clipped()
    for e in FIRST_ESTIMATORS:
        np.testing.assert_array_equal(clipped["first"][e], np.maximum(o.first[e], 0))
    assert np.r_[[o.first[e] for e in FIRST_ESTIMATORS]].min() < 0  # raw untouched
    d_json = o.to_dict()
    assert d_json["raw"]["first"]["saltelli2010"] is o.first["saltelli2010"]


def test_json_round_trip(tmp_path):
    d = uq.SaltelliDesign(ishigami_space(), 128, seed=1, full_space=None)
    y = ishigami(d.X)
    y[5] = np.nan
    with pytest.warns(UserWarning):
        res = uq.analyze_sobol(d, {"a": y, "b": y**2}, n_boot=30, config={"note": "test"})
    path = res.to_json(tmp_path / "r.json")
    back = uq.load(path)
    assert isinstance(back, uq.SobolResult)
    assert back.inputs == res.inputs and back.design == res.design and back.config == res.config
    for k, o in res.outputs.items():
        b = back.outputs[k]
        assert (b.M, b.n_excluded, b.notes) == (o.M, o.n_excluded, o.notes)
        np.testing.assert_array_equal(b.excluded_blocks, o.excluded_blocks)
        for attr in ("first", "total", "first_ci", "total_ci", "first_se", "total_se"):
            for e, v in getattr(o, attr).items():
                np.testing.assert_array_equal(getattr(b, attr)[e], v)
    rebuilt = uq.SaltelliDesign.from_config(back.design)
    np.testing.assert_array_equal(rebuilt.X, d.X)


def test_bad_outputs():
    d = uq.SaltelliDesign(ishigami_space(), 16, seed=1, full_space=None)
    with pytest.raises(ValueError, match="one value per"):
        uq.analyze_sobol(d, np.zeros(d.n - 1))
    with pytest.raises(ValueError, match="expected"):
        uq.analyze_sobol(d, np.zeros((d.n, 2, 2)))
    with pytest.raises(ValueError, match="one value per"):
        uq.sobol(lambda X: X[:-1, 0], d)
    with pytest.raises(ValueError, match="conf_level"):
        uq.analyze_sobol(d, ishigami(d.X), conf_level=1.5)
    with pytest.raises(ValueError, match="n_boot"):
        uq.analyze_sobol(d, ishigami(d.X), n_boot=1)


def test_one_batch_for_the_whole_design():
    calls = []

    def f(X):
        calls.append(X.shape)
        return ishigami(X)

    d = uq.SaltelliDesign(ishigami_space(), 100, seed=1, full_space=None)
    uq.sobol(f, d, n_boot=0)
    assert calls == [(500, 3)]
