"""Saltelli designs: the paper's C_i construction, held inputs, samplers, seeds and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import uq
from uq.functions import ishigami_space
from warpnet.params import SPACE, ParameterSpace


def test_paper_scheme_rows_and_c_i():
    d = uq.SaltelliDesign(["X_D", "Y_D", "Z_D"], 500, seed=0)
    assert d.n == 2500 and d.X.shape == (2500, 18) and d.X_sub.shape == (2500, 3)  # M (p + 2)
    A, B, C = d.split(d.X_sub)
    np.testing.assert_array_equal(A, d.A)
    np.testing.assert_array_equal(B, d.B)
    for i in range(3):  # C_i = B with column i taken from A
        expect = d.B.copy()
        expect[:, i] = d.A[:, i]
        np.testing.assert_array_equal(C[i], expect)
    lo, hi = SPACE.lower[:3], SPACE.upper[:3]
    assert np.all(d.X_sub >= lo) and np.all(d.X_sub <= hi)
    # A and B are independent draws, not copies
    assert abs(np.corrcoef(d.A[:, 0], d.B[:, 0])[0, 1]) < 0.2  # |r| of 500 independent pairs: SE 0.045


def test_held_inputs_default_means_and_given_base():
    d = uq.SaltelliDesign(["Y_D", "F_T"], 8, seed=1)
    cols = [SPACE.index("Y_D"), SPACE.index("F_T")]
    held = [j for j in range(18) if j not in cols]
    np.testing.assert_array_equal(d.X[:, held], np.broadcast_to(SPACE.mean[held], (d.n, 16)))
    np.testing.assert_array_equal(d.X[:, cols], d.X_sub)
    d2 = uq.SaltelliDesign(["Y_D"], 8, seed=1, base={"X_D": 3.0, "theta_2": 40.0})
    assert np.all(d2.X[:, SPACE.index("X_D")] == 3.0) and np.all(d2.X[:, SPACE.index("theta_2")] == 40.0)
    assert np.all(d2.X[:, SPACE.index("F_T")] == 8.5)


@pytest.mark.parametrize("sampler", ["random", "lhs", "sobol"])
def test_seeded_and_reproducible(sampler):
    a = uq.SaltelliDesign(ishigami_space(), 64, sampler=sampler, seed=5, full_space=None)
    b = uq.SaltelliDesign(ishigami_space(), 64, sampler=sampler, seed=5, full_space=None)
    c = uq.SaltelliDesign(ishigami_space(), 64, sampler=sampler, seed=6, full_space=None)
    np.testing.assert_array_equal(a.X, b.X)
    assert not np.array_equal(a.X, c.X)
    np.testing.assert_array_equal(uq.SaltelliDesign.from_config(a.config()).X, a.X)


def test_lhs_is_stratified():
    d = uq.SaltelliDesign(ishigami_space(), 50, sampler="lhs", seed=2, full_space=None)
    u = (d.A - d.lower) / (d.upper - d.lower)
    for j in range(3):  # one point in each of the 50 strata of every column
        assert sorted(np.floor(u[:, j] * 50).astype(int)) == list(range(50))


def test_sobol_needs_power_of_two():
    with pytest.raises(ValueError, match="power of two.*nearest 256 or 512"):
        uq.SaltelliDesign(ishigami_space(), 500, sampler="sobol", full_space=None)
    uq.SaltelliDesign(ishigami_space(), 512, sampler="sobol", full_space=None)


def test_bad_design_input():
    with pytest.raises(ValueError, match="M >= 2"):
        uq.SaltelliDesign(ishigami_space(), 1, full_space=None)
    with pytest.raises(TypeError, match="integer"):
        uq.SaltelliDesign(ishigami_space(), 10.5, full_space=None)
    with pytest.raises(ValueError, match="unknown sampler"):
        uq.SaltelliDesign(ishigami_space(), 10, sampler="halton", full_space=None)
    with pytest.raises(ValueError, match="inverted"):
        uq.Box(["a", "b"], [0.0, 1.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="empty"):
        uq.Box(["a"], [2.0], [2.0])
    with pytest.raises(ValueError, match="not finite"):
        uq.Box(["a"], [0.0], [np.inf])
    with pytest.raises(ValueError, match="invalid"):  # the ParameterSpace's own check
        uq.SaltelliDesign(ParameterSpace(["X_D"], bounds={"X_D": (5.0, -5.0)}), 10)
    with pytest.raises(ValueError, match="unknown input"):
        uq.SaltelliDesign(["X_D", "nope"], 10)
    with pytest.raises(ValueError, match="full_space=None"):
        uq.SaltelliDesign(ishigami_space(), 10)  # x1.. are not scenario inputs
    with pytest.raises(ValueError, match="not in"):
        uq.SaltelliDesign(["X_D"], 10, base={"bogus": 1.0})
    with pytest.raises(ValueError, match="not finite"):
        uq.SaltelliDesign(["X_D"], 10, base={"Y_D": np.nan})
    d = uq.SaltelliDesign(["X_D"], 10)
    with pytest.raises(ValueError, match="rows"):
        d.split(np.zeros(29))


def test_noise_box():
    box = uq.noise_box(half_width=4.8)
    assert box.names == ("noise_X_D", "noise_Y_D", "noise_Z_D")
    np.testing.assert_array_equal(box.lower, [-4.8] * 3)
    with pytest.raises(ValueError, match="half-width"):
        uq.noise_box(half_width=0.0)
    with pytest.raises(ValueError, match="not in this space"):
        uq.noise_box(["W"], 1.0)
