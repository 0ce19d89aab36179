"""The closing segment's force law (kernels.closing.segment_law): the winch line is a tension-only
link capped at the stall tension, the lock link a tension-only link, and the force is antisymmetric
bit for bit (the fused kernel evaluates a segment at its first anchor and negates it for the second)."""

import numpy as np
import warp as wp

import warpnet
from kernels.closing import segment_law
from kernels.threads import link_force
from kernels.types import ModelData


@wp.kernel
def _laws(m: ModelData, xi: wp.array(dtype=wp.vec3), vi: wp.array(dtype=wp.vec3), xj: wp.array(dtype=wp.vec3),
          vj: wp.array(dtype=wp.vec3), rest: float, locked: int, lock_rest: float,
          f_ij: wp.array(dtype=wp.vec3), f_ji: wp.array(dtype=wp.vec3), line: wp.array(dtype=wp.vec3),
          lock: wp.array(dtype=wp.vec3)):
    t = wp.tid()
    f_ij[t] = segment_law(m, 0, rest, locked, lock_rest, xi[t], vi[t], xj[t], vj[t])
    f_ji[t] = segment_law(m, 0, rest, locked, lock_rest, xj[t], vj[t], xi[t], vi[t])
    line[t] = link_force(xi[t], vi[t], xj[t], vj[t], rest, m.k_seg, m.seg_c[0])
    lock[t] = link_force(xi[t], vi[t], xj[t], vj[t], lock_rest, m.k_lock, m.lock_c[0])


def _eval(max_tension, locked: int, rest=1.0, lock_rest=0.5, seed=0, n=256):
    cfg = warpnet.small().replace(closing={"max_tension": max_tension})
    sim = warpnet.Simulator(cfg, device="cpu")
    m = sim._device_model(0, np.zeros(0, np.int64))
    rng = np.random.default_rng(seed)
    xi = rng.normal(size=(n, 3)).astype(np.float32)
    xj = (xi + rng.normal(size=(n, 3)) * rng.uniform(0.1, 3.0, (n, 1))).astype(np.float32)
    vi, vj = (rng.normal(size=(n, 3)).astype(np.float32) for _ in range(2))
    arrs = [wp.array(a, dtype=wp.vec3) for a in (xi, vi, xj, vj)]
    outs = [wp.zeros(n, dtype=wp.vec3) for _ in range(4)]
    wp.launch(_laws, dim=n, inputs=[m, *arrs, rest, locked, lock_rest, *outs])
    return (xi, xj, *(o.numpy() for o in outs), cfg.closing.max_tension)


def test_winch_line_is_the_link_force_below_the_stall_tension():
    xi, xj, f_ij, f_ji, line, _, cap = _eval(None, locked=0)  # no cap
    np.testing.assert_array_equal(f_ij, line)
    assert (np.linalg.norm(line, axis=1) > 0).sum() > 50  # many taut, some slack segments
    np.testing.assert_array_equal(f_ji, -f_ij)  # bit for bit


def test_winch_line_is_capped_at_the_stall_tension():
    xi, xj, f_ij, f_ji, line, _, cap = _eval(22.0, locked=0)
    t_free = np.linalg.norm(line.astype(np.float64), axis=1)
    t = np.linalg.norm(f_ij.astype(np.float64), axis=1)
    stalled = t_free > cap
    assert 20 < stalled.sum() < len(t) - 20
    np.testing.assert_allclose(t[stalled], cap, rtol=1e-6)
    np.testing.assert_allclose(f_ij[~stalled], line[~stalled], rtol=1e-6, atol=1e-6)
    # along the separation, pulling i towards j
    e = (xj - xi) / np.linalg.norm(xj - xi, axis=1, keepdims=True)
    np.testing.assert_allclose(f_ij[stalled], e[stalled] * cap, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(f_ji, -f_ij)


def test_locked_pair_adds_the_lock_link():
    xi, xj, f_ij, f_ji, line, lock, _ = _eval(None, locked=1)
    np.testing.assert_array_equal(f_ij, line + lock)
    assert (np.linalg.norm(lock, axis=1) > 0).sum() > 50
    np.testing.assert_array_equal(f_ji, -f_ij)
