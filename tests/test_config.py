"""Configs, presets and the 18-input parameter space: values, conversion, validation messages."""

import math

import numpy as np
import pytest

import warpnet
from warpnet.params import NAMES, SPACE, ParameterSpace


def test_reference_values_match_model_md():
    cfg = warpnet.reference()
    assert cfg.net.n_side == 23 and cfg.net.mesh == pytest.approx(1.0)
    assert cfg.net.n_knots == 529 and cfg.net.n_threads == 1012
    k = cfg.material.youngs_modulus * cfg.material.thread_area / cfg.net.mesh
    assert k == pytest.approx(5.50e4, rel=1e-3)
    assert cfg.mission.t_max == 35.0
    it, _, ia = cfg.target.inertia
    assert ia == pytest.approx(9000 * 1.95**2 / 2) and it == pytest.approx(9000 * (3 * 1.95**2 + 121) / 12)


def test_presets_and_round_trip():
    for name in warpnet.config.PRESETS:
        cfg = warpnet.preset(name)
        assert warpnet.SimConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="unknown preset"):
        warpnet.preset("nope")
    cfg = warpnet.reference().replace(integrator={"dt": 5e-5})
    assert cfg.integrator.dt == 5e-5 and cfg.net == warpnet.reference().net


@pytest.mark.parametrize("group,field,value,msg", [
    ("net", "n_side", 6, r"net.n_side = 6 is invalid: allowed an odd integer >= 5"),
    ("net", "n_side", 3, r"net.n_side"),
    ("integrator", "dt", -1.0, r"integrator.dt = -1.0 is invalid: allowed > 0"),
    ("integrator", "steps_per_launch", 7, r"steps_per_launch = 7"),
    ("integrator", "fast_math", 1, r"integrator.fast_math = 1 is invalid: allowed True or False"),
    ("integrator", "shared_prefix", "yes",
     r"integrator.shared_prefix = .yes. is invalid: allowed True or False"),
    ("material", "damping_model", "x", r"material.damping_model"),
    ("closing", "law", "rope", r"closing.law = 'rope'"),
    ("mission", "close_trigger", "any", r"mission.close_trigger"),
    ("contact", "stiffness", float("nan"), r"contact.stiffness = nan"),
])
def test_config_validation_names_field_value_and_range(group, field, value, msg):
    with pytest.raises(ValueError, match=msg):
        warpnet.reference().replace(**{group: {field: value}})


def test_space_order_bounds_means():
    assert SPACE.names == NAMES and SPACE.dim == 18
    assert NAMES[:3] == ("X_D", "Y_D", "Z_D") and NAMES[-1] == "F_T"
    m = dict(zip(NAMES, SPACE.mean, strict=True))
    assert (m["X_D"], m["Z_D"], m["w_Dz0"], m["psi_1"], m["theta_3"], m["F_T"]) == (0, -50, 17.5, 0, 45, 8.5)


def test_unit_conversion_round_trip():
    rng = np.random.default_rng(0)
    u = rng.random((50, 18))
    x = SPACE.from_unit(u)
    np.testing.assert_allclose(SPACE.to_unit(x), u)
    si = SPACE.to_si(x)
    np.testing.assert_allclose(si[:, 3:13], np.radians(x[:, 3:13]))
    np.testing.assert_allclose(si[:, [0, 1, 2, 17]], x[:, [0, 1, 2, 17]])
    rec = SPACE.to_records(x)
    np.testing.assert_array_equal(SPACE.from_records(rec), x)
    st = np.zeros(50, dtype=[(n, float) for n in NAMES])
    for n in NAMES:
        st[n] = rec[n]
    np.testing.assert_array_equal(SPACE.from_records(st), x)


def test_subspace_and_embedding():
    sub = ParameterSpace(["Z_D", "X_D"], bounds={"X_D": (-2, 2)})
    assert sub.names == ("Z_D", "X_D") and tuple(sub.lower) == (-60, -2)
    full = sub.full(np.array([[-45.0, 1.0]]))
    assert full.shape == (1, 18) and full[0, 0] == 1.0 and full[0, 2] == -45.0 and full[0, 17] == 8.5
    with pytest.raises(ValueError, match="unknown input"):
        ParameterSpace(["X_D", "Q"])
    with pytest.raises(ValueError, match="invalid: need finite lower < upper"):
        ParameterSpace(["X_D"], bounds={"X_D": (3, 1)})


def test_validate_messages():
    x = SPACE.mean[None].copy()
    x[0, 17] = 12.5
    with pytest.raises(ValueError, match=r"F_T \(column 17\) of row 0 is 12.5 N: allowed range \[5, 12\] N"):
        SPACE.validate(x)
    x[0, 17] = math.inf
    with pytest.raises(ValueError, match="must be finite"):
        SPACE.validate(x)
    with pytest.raises(ValueError, match=r"shape \(n, 18\)"):
        SPACE.validate(np.zeros((2, 3)))
