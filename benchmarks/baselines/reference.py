"""Independent float64 reference of the warpnet tether-net capture model.

Written from ``docs/physics.md`` (the discrete equations) and ``shared/MODEL.md`` only, without looking at
the Warp kernels, so that it can serve as their fidelity reference. One world at a time, vectorised NumPy.

Two integrators of the same equations:

* :func:`simulate_fixed_step`: the kernels' scheme (semi-implicit Euler, ``v += dt F/m; x += dt v``) in
  float64, with the same per-step phase logic evaluated at the start of every step at ``t_n = n dt``,
  the target rotation by float64 RK4 at the step, and the contact friction floor
  ``v_reg = max(friction_velocity, mu F_n dt / m)``.
* :func:`simulate_rk23`: ``scipy.integrate.solve_ivp(method="RK23")`` (Bogacki-Shampine 3(2), the paper's
  method) on the continuous equations, the target's rotation inside the ODE state, the phases switched
  by integrating piecewise between events. The friction regularisation uses the fixed
  ``friction_velocity`` only (no step exists to derive a floor from).

Layout: a world's nodes are the ``N*N`` knots (index ``r*N + c``) followed by MU1..MU4; the node state
is an ``(n_nodes, 6)`` array ``Y = [x | v]``. Every link (net threads, corner threads, main tether,
12 closing segments, 12 lock links) is one row of a sparse incidence matrix ``D`` (``+1`` at ``j``,
``-1`` at ``i``), so ``D @ Y`` gives all relative positions and velocities in one product and
``-D.T @ (f e)`` scatters the link forces. Inactive links carry ``k = c = 0``.

Choices where docs/physics.md leaves room (all in one place):

* per step, in this order: divergence check, t_open, FREE -> THRUST, THRUST -> CLOSING, locks, DONE
  (so locks are also evaluated at the t_close step and at t_end); a step's forces use its updated phase;
* SDF gradient: the ``(a u + b s_z k)/sqrt(a^2 + b^2)`` form applies IN the edge region (a > 0, b > 0);
  ``s_z = +1`` at ``p_z = 0``;
* ``damping_model = "stiffness_proportional"`` applies to the net and corner threads; the tether keeps
  ``c = 2 xi sqrt(k m_centre)``; closing segments and lock links always use the reduced-mass law;
* knot radius: a sphere of thread density holding the interior knot mass;
* side anchors at ``round(f (N - 1))`` for the configured fractions (7 and 15 for N = 23);
* fuel of a world that diverged during THRUST counts the thrust time up to the freeze.

Lock links: docs/physics.md makes them zero-length, so a pair locking at distance d < lock_distance is
pulled by ``k_lock d`` (10 kN at 1 m) on 2-3 g anchors, which throws them past ``max_speed`` and flags the
world diverged. ``lock_rest="at_lock"`` (natural length = the distance at locking) is offered as a variant.

The free net is chaotic once its threads go taut (a 1e-9 m/s perturbation grows by four orders of
magnitude in the first 0.25 s and reaches cm at the knots within about 0.6 s), so trajectories of two
correct integrators (or float32 and float64) agree pointwise only over about a second of taut flight;
compare captures through their QoIs and statistics.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp
from scipy.spatial import ConvexHull, QhullError


def _import_warpnet(name: str):
    """Import ``warpnet.<name>`` as a submodule; fall back to loading the file when the package's
    ``__init__`` cannot be imported (for example when Warp is missing)."""
    try:
        return importlib.import_module(f"warpnet.{name}")
    except ImportError:
        path = Path(__file__).resolve().parents[2] / "warpnet" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(f"_warpnet_ref_{name}", path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        return mod


_params = _import_warpnet("params")
_config = _import_warpnet("config")
SimConfig = _config.SimConfig

__all__ = [
    "FREE",
    "THRUST",
    "CLOSING",
    "DONE",
    "NetModel",
    "PhaseState",
    "quat_to_rotmat",
    "euler321_to_quat",
    "target_rotation_rk4",
    "torque_free_axisymmetric",
    "hull_volume_area",
    "compute_cqi",
    "simulate_fixed_step",
    "simulate_rk23",
]

FREE, THRUST, CLOSING, DONE = 0, 1, 2, 3
PHASE_NAMES = {FREE: "FREE", THRUST: "THRUST", CLOSING: "CLOSING", DONE: "DONE"}


# ----------------------------------------------------------------------------------------------------
# Rigid-body rotation of the target
# ----------------------------------------------------------------------------------------------------
def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions ``(w, x, y, z)``."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quat_to_rotmat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (body to inertial) of a quaternion ``(w, x, y, z)`` (normalised here)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def euler321_to_quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion of ``R0 = Rz(yaw) Ry(pitch) Rx(roll)`` (angles in rad)."""
    qx = np.array([math.cos(0.5 * roll), math.sin(0.5 * roll), 0.0, 0.0])
    qy = np.array([math.cos(0.5 * pitch), 0.0, math.sin(0.5 * pitch), 0.0])
    qz = np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])
    return quat_mul(qz, quat_mul(qy, qx))


def _rot_rhs(q: tuple, w: tuple, inertia: tuple) -> tuple:
    """Right-hand side of the torque-free Euler equations and quaternion kinematics (pure floats)."""
    qw, qx, qy, qz = q
    wx, wy, wz = w
    i1, i2, i3 = inertia
    # I w' = -(w x I w)
    dwx = (i2 - i3) * wy * wz / i1
    dwy = (i3 - i1) * wz * wx / i2
    dwz = (i1 - i2) * wx * wy / i3
    # q' = 0.5 q (0, w)
    dqw = 0.5 * (-qx * wx - qy * wy - qz * wz)
    dqx = 0.5 * (qw * wx + qy * wz - qz * wy)
    dqy = 0.5 * (qw * wy - qx * wz + qz * wx)
    dqz = 0.5 * (qw * wz + qx * wy - qy * wx)
    return (dqw, dqx, dqy, dqz), (dwx, dwy, dwz)


def target_rotation_rk4(q0: np.ndarray, w0: np.ndarray, inertia: tuple[float, float, float], dt: float,
                        n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Classic RK4 of the torque-free rotation at step ``dt``, q renormalised after every step.

    Args:
        q0: initial quaternion ``(w, x, y, z)``, body to inertial.
        w0: initial body rates, rad/s.
        inertia: principal moments ``(I1, I2, I3)``.
        dt: step, s.
        n_steps: number of steps.

    Returns:
        ``(q, w)`` of shapes ``(n_steps + 1, 4)`` and ``(n_steps + 1, 3)``; row n is the state at ``n dt``.
    """
    qs = np.empty((n_steps + 1, 4))
    ws = np.empty((n_steps + 1, 3))
    q = tuple(float(a) for a in np.asarray(q0) / np.linalg.norm(q0))
    w = tuple(float(a) for a in w0)
    inertia = tuple(float(a) for a in inertia)
    qs[0] = q
    ws[0] = w
    h2, h6 = 0.5 * dt, dt / 6.0
    for n in range(1, n_steps + 1):
        k1q, k1w = _rot_rhs(q, w, inertia)
        k2q, k2w = _rot_rhs(tuple(a + h2 * b for a, b in zip(q, k1q, strict=True)),
                            tuple(a + h2 * b for a, b in zip(w, k1w, strict=True)), inertia)
        k3q, k3w = _rot_rhs(tuple(a + h2 * b for a, b in zip(q, k2q, strict=True)),
                            tuple(a + h2 * b for a, b in zip(w, k2w, strict=True)), inertia)
        k4q, k4w = _rot_rhs(tuple(a + dt * b for a, b in zip(q, k3q, strict=True)),
                            tuple(a + dt * b for a, b in zip(w, k3w, strict=True)), inertia)
        q = tuple(a + h6 * (b1 + 2 * b2 + 2 * b3 + b4)
                  for a, b1, b2, b3, b4 in zip(q, k1q, k2q, k3q, k4q, strict=True))
        w = tuple(a + h6 * (b1 + 2 * b2 + 2 * b3 + b4)
                  for a, b1, b2, b3, b4 in zip(w, k1w, k2w, k3w, k4w, strict=True))
        nq = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        q = (q[0] / nq, q[1] / nq, q[2] / nq, q[3] / nq)
        qs[n] = q
        ws[n] = w
    return qs, ws


def _expm_skew(axis_angle: np.ndarray) -> np.ndarray:
    """``exp([a]x)`` by Rodrigues' formula."""
    th = float(np.linalg.norm(axis_angle))
    if th < 1e-300:
        return np.eye(3)
    k = axis_angle / th
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * kx + (1 - math.cos(th)) * kx @ kx


def torque_free_axisymmetric(r0: np.ndarray, w0: np.ndarray, i_t: float, i_a: float,
                             t: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form torque-free motion of an axisymmetric body ``I = diag(I_t, I_t, I_a)``.

    ``R(t) = exp(t |L|/I_t [l]x) R0 exp(t (I_t - I_a)/I_t w_z [e_z]x)``, l the inertial direction of the
    angular momentum ``L = R0 I w0``; the body rates follow as ``w(t) = R(t)^T L / I`` componentwise.

    Returns:
        ``(R(t), w(t))``.
    """
    inertia = np.array([i_t, i_t, i_a])
    big_l = r0 @ (inertia * w0)
    lam = (i_t - i_a) / i_t * w0[2]
    rot = _expm_skew(t * big_l / i_t) @ r0 @ _expm_skew(np.array([0.0, 0.0, t * lam]))
    return rot, (rot.T @ big_l) / inertia


# ----------------------------------------------------------------------------------------------------
# Convex hull and CQI
# ----------------------------------------------------------------------------------------------------
def hull_volume_area(points: np.ndarray) -> tuple[float, float, bool]:
    """Volume and area of the convex hull of ``points`` ``(n, 3)``.

    A flat (or degenerate) hull has volume 0 and area twice the 2-D hull area of the projection on the
    best-fit plane (both faces).

    Returns:
        ``(volume, area, flat)``.
    """
    pts = np.asarray(points, dtype=float)
    centred = pts - pts.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[0] > 0 and sv[2] > 1e-10 * sv[0]:
        try:
            hull = ConvexHull(pts)
            return float(hull.volume), float(hull.area), False
        except QhullError:
            pass
    if sv[0] == 0 or sv[1] <= 1e-12 * sv[0]:
        return 0.0, 0.0, True
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    proj = centred @ vt[:2].T
    try:
        area2d = float(ConvexHull(proj).volume)
    except QhullError:
        area2d = 0.0
    return 0.0, 2.0 * area2d, True


def compute_cqi(cfg: SimConfig, knots: np.ndarray, knot_mass: np.ndarray, target_pos: np.ndarray,
                locked: int, diverged: bool = False) -> dict[str, Any]:
    """Capture Quality Index of the knots (MUs excluded) at ``t_end``.

    ``CQI = 0.1 |V_n - V_D|/V_D + 0.1 |S_n - S_D|/S_D + 0.8 q_n / L_c``, success ``CQI < 2.5`` and more than
    10 locked pairs, world not diverged.

    Returns:
        dict with ``V_n, S_n, q_n, cqi, success, hull_flat``.
    """
    tg = cfg.target
    radius, length = 0.5 * tg.diameter, tg.length
    v_d = math.pi * radius**2 * length
    s_d = 2 * math.pi * radius * length + 2 * math.pi * radius**2
    l_c = min(radius, 0.5 * length)
    if not np.all(np.isfinite(knots)):
        return {"V_n": math.nan, "S_n": math.nan, "q_n": math.nan, "cqi": math.nan, "success": False,
                "hull_flat": False}
    vol, area, flat = hull_volume_area(knots)
    com = (knot_mass[:, None] * knots).sum(axis=0) / knot_mass.sum()
    q_n = float(np.linalg.norm(com - np.asarray(target_pos, dtype=float)))
    cqi = 0.1 * abs(vol - v_d) / v_d + 0.1 * abs(area - s_d) / s_d + 0.8 * q_n / l_c
    return {"V_n": vol, "S_n": area, "q_n": q_n, "cqi": float(cqi),
            "success": bool(cqi < 2.5 and locked > 10 and not diverged), "hull_flat": flat}


# ----------------------------------------------------------------------------------------------------
# The model of one world
# ----------------------------------------------------------------------------------------------------
@dataclass
class PhaseState:
    """Per-world phase state.

    Attributes:
        phase: FREE, THRUST, CLOSING or DONE.
        t_close: closing time, s (nan before).
        seg_len0: the 12 closing-segment lengths at ``t_close``, m.
        locked: the 12 lock flags (pair s joins anchors s and s+1 mod 12).
        lock_len: natural length of each lock link, m (0 as in docs/physics.md; the pair distance at
            locking with the ``lock_rest="at_lock"`` variant).
    """

    phase: int = FREE
    t_close: float = math.nan
    seg_len0: np.ndarray = field(default_factory=lambda: np.zeros(12))
    locked: np.ndarray = field(default_factory=lambda: np.zeros(12, dtype=bool))
    lock_len: np.ndarray = field(default_factory=lambda: np.zeros(12))

    def copy(self) -> PhaseState:
        return PhaseState(self.phase, self.t_close, self.seg_len0.copy(), self.locked.copy(),
                          self.lock_len.copy())


class NetModel:
    """Topology, masses, initial state and force function of one world.

    Args:
        cfg: the simulation config.
        scenario: the 18 inputs, ``(18,)`` in the physical table units (m, deg, deg/s, N).
        lock_rest: natural length of a lock link: ``"at_lock"`` (the pair distance when it locked, as
            docs/physics.md and the kernels) or ``"zero"`` (MODEL.md's zero-length link, which
            diverges one step after the first lock).
    """

    def __init__(self, cfg: SimConfig, scenario: np.ndarray, lock_rest: str = "at_lock"):
        if lock_rest not in ("zero", "at_lock"):
            raise ValueError(f"lock_rest = {lock_rest!r}: allowed 'zero' or 'at_lock'")
        self.lock_rest = lock_rest
        self.cfg = cfg
        scen = np.asarray(scenario, dtype=float).reshape(-1)
        if scen.shape != (18,):
            raise ValueError(f"scenario must have 18 entries {list(_params.NAMES)}; got shape {scen.shape}")
        si = _params.SPACE.to_si(scen)[0]
        self.scenario = scen
        net, mat, mu, tc = cfg.net, cfg.material, cfg.mu, cfg.contact
        n_side = net.n_side
        self.N = n_side
        self.n_knots = n_side * n_side
        self.n_nodes = self.n_knots + 4
        self.mu_idx = np.arange(self.n_knots, self.n_knots + 4)
        l0 = net.side_length / (n_side - 1)
        self.l0 = l0
        area = math.pi * (0.5 * mat.thread_diameter) ** 2
        rho = mat.density
        s = net.packed_fraction * l0
        self.s_pack = s

        # ---- nodes: positions, masses ------------------------------------------------------------
        def kid(r: int, c: int) -> int:
            return r * n_side + c

        rr, cc = np.meshgrid(np.arange(n_side), np.arange(n_side), indexing="ij")
        x0 = np.zeros((self.n_nodes, 3))
        x0[: self.n_knots, 0] = (cc * s).ravel()
        x0[: self.n_knots, 1] = (rr * s).ravel()
        v0 = np.zeros((self.n_nodes, 3))
        corners = [(0, 0), (0, n_side - 1), (n_side - 1, 0), (n_side - 1, n_side - 1)]
        signs = np.array([(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)])
        self.mu_signs = signs
        self.corner_knots = np.array([kid(r, c) for r, c in corners])
        a = math.radians(mu.eject_angle_deg)
        for m in range(4):
            sx, sy = signs[m]
            x0[self.n_knots + m] = x0[self.corner_knots[m]] + s * np.array([sx, sy, 0.0])
            v0[self.n_knots + m] = mu.eject_speed * np.array([math.sin(a) * sx / math.sqrt(2),
                                                               math.sin(a) * sy / math.sqrt(2), -math.cos(a)])
        self.x0, self.v0 = x0, v0

        # net threads: horizontal (r, c)-(r, c+1), vertical (r, c)-(r+1, c)
        hi = (rr[:, :-1] * n_side + cc[:, :-1]).ravel()
        hj = hi + 1
        vi = (rr[:-1, :] * n_side + cc[:-1, :]).ravel()
        vj = vi + n_side
        ti = np.concatenate([hi, vi])
        tj = np.concatenate([hj, vj])
        n_thr = ti.size
        mass = np.zeros(self.n_nodes)
        m_thread = rho * area * l0
        np.add.at(mass, ti, 0.5 * m_thread)
        np.add.at(mass, tj, 0.5 * m_thread)
        corner_len = math.sqrt(2.0) * l0
        corner_area = mat.corner_area_factor * area
        m_corner = rho * corner_area * corner_len
        mass[self.corner_knots] += 0.5 * m_corner
        mass[self.mu_idx] = mu.mass + 0.5 * m_corner
        self.mass = mass
        self.inv_mass = 1.0 / mass
        self.knot_mass = mass[: self.n_knots].copy()
        m_interior = 2.0 * m_thread  # 4 threads, half each
        if tc.knot_radius is None:
            knot_radius = (3.0 * m_interior / (4.0 * math.pi * rho)) ** (1.0 / 3.0)
        else:
            knot_radius = float(tc.knot_radius)
        self.knot_radius = knot_radius
        self.radius = np.full(self.n_nodes, knot_radius)
        self.radius[self.mu_idx] = mu.radius
        self.mu_fric = np.full(self.n_nodes, tc.mu_knot)
        self.mu_fric[self.mu_idx] = tc.mu_mu
        self.c_contact = 2.0 * tc.damping_ratio * np.sqrt(tc.stiffness * mass)

        # ---- links ---------------------------------------------------------------------------------
        xi = mat.damping_ratio

        def damping(k: np.ndarray, mi: np.ndarray, mj: np.ndarray) -> np.ndarray:
            if mat.damping_model == "stiffness_proportional":
                return 2.0 * xi * k / mat.omega1
            return 2.0 * xi * np.sqrt(k * mi * mj / (mi + mj))

        k_thr = np.full(n_thr, mat.youngs_modulus * area / l0)
        c_thr = damping(k_thr, mass[ti], mass[tj])
        # corner threads: corner knot i, MU j
        ci_, cj_ = self.corner_knots.copy(), self.mu_idx.copy()
        k_cor = np.full(4, mat.youngs_modulus * corner_area / corner_len)
        c_cor = damping(k_cor, mass[ci_], mass[cj_])
        # main tether: chaser (fixed, handled by an offset) -> centre knot
        centre = kid((n_side - 1) // 2, (n_side - 1) // 2)
        self.centre_knot = centre
        half = 0.5 * (n_side - 1) * s
        self.chaser = np.array([half, half, cfg.tether.height])
        a_t = math.pi * (0.5 * cfg.tether.diameter) ** 2
        k_t = mat.youngs_modulus * a_t / cfg.tether.rest_length
        c_t = 2.0 * xi * math.sqrt(k_t * mass[centre])
        if not cfg.tether.enabled:
            k_t = c_t = 0.0
        # closing anchors around the perimeter
        fa, fb = cfg.closing.anchor_fractions
        a1 = int(round(fa * (n_side - 1)))
        a2 = int(round(fb * (n_side - 1)))
        self.a1, self.a2 = a1, a2
        nm = n_side - 1
        ring = [(0, 0), (0, a1), (0, a2), (0, nm), (a1, nm), (a2, nm), (nm, nm), (nm, a2), (nm, a1),
                (nm, 0), (a2, 0), (a1, 0)]
        self.anchors = np.array([kid(r, c) for r, c in ring])
        self.pair_a = self.anchors
        self.pair_b = np.roll(self.anchors, -1)
        cl = cfg.closing
        mu_pair = mass[self.pair_a] * mass[self.pair_b] / (mass[self.pair_a] + mass[self.pair_b])
        self.c_closing = 2.0 * cl.damping_ratio * np.sqrt(cl.stiffness * mu_pair)
        self.c_lock = 2.0 * cl.damping_ratio * np.sqrt(cl.lock_stiffness * mu_pair)

        li = np.concatenate([ti, ci_, [centre], self.pair_a, self.pair_a])
        lj = np.concatenate([tj, cj_, [centre], self.pair_b, self.pair_b])
        # tether row: i = j = centre; the incidence row has +1 at the centre only (chaser as offset)
        self.n_links = li.size
        self.sl_thr = slice(0, n_thr)
        self.sl_cor = slice(n_thr, n_thr + 4)
        self.row_tether = n_thr + 4
        self.sl_cl = slice(n_thr + 5, n_thr + 17)
        self.sl_lock = slice(n_thr + 17, n_thr + 29)
        self.link_i, self.link_j = li, lj
        rows = np.concatenate([np.arange(self.n_links), np.arange(self.n_links)])
        cols = np.concatenate([lj, li])
        vals = np.concatenate([np.ones(self.n_links), -np.ones(self.n_links)])
        keep = np.ones(rows.size, dtype=bool)
        keep[self.n_links + self.row_tether] = False  # tether: no -1 entry (other end is the chaser)
        self.D = sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(self.n_links, self.n_nodes))
        self.DTneg = (-self.D.T).tocsr()
        self.rest0 = np.concatenate([np.full(n_thr, l0), np.full(4, corner_len), [cfg.tether.rest_length],
                                     np.zeros(24)])
        self.k0 = np.concatenate([k_thr, k_cor, [k_t], np.zeros(24)])
        self.c0 = np.concatenate([c_thr, c_cor, [c_t], np.zeros(24)])
        self.rest = self.rest0.copy()
        self.k = self.k0.copy()
        self.c = self.c0.copy()
        self.fconst = np.zeros(self.n_links)

        # ---- target ----------------------------------------------------------------------------------
        self.P = si[0:3].copy()
        self.q0 = euler321_to_quat(si[3], si[4], si[5])
        self.w0 = si[6:9].copy()
        tg = cfg.target
        self.R_cyl = 0.5 * tg.diameter
        self.h_cyl = 0.5 * tg.length
        m_t = tg.mass
        i_t = m_t * (3 * self.R_cyl**2 + tg.length**2) / 12.0
        self.inertia = (i_t, i_t, 0.5 * m_t * self.R_cyl**2)
        rmax = float(self.radius.max())
        self.bound2 = (math.hypot(self.R_cyl, self.h_cyl) + rmax) ** 2

        # ---- thrust ------------------------------------------------------------------------------------
        psi, theta, f_t = si[9:13], si[13:17], si[17]
        self.F_T = float(f_t)
        self.thrust = np.stack([signs[:, 0] * f_t * np.sin(theta) * np.cos(psi),
                                signs[:, 1] * f_t * np.sin(theta) * np.sin(psi),
                                -f_t * np.cos(theta)], axis=1)
        self.n_contacts = 0
        self._phase_key = None

    # ------------------------------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """The packed state at t = 0 as an ``(n_nodes, 6)`` array ``[x | v]``."""
        return np.concatenate([self.x0, self.v0], axis=1)

    def segment_lengths(self, x: np.ndarray) -> np.ndarray:
        """The 12 anchor-pair distances, m."""
        return np.linalg.norm(x[self.pair_b] - x[self.pair_a], axis=1)

    def configure_phase(self, ps: PhaseState, t: float) -> None:
        """Set the per-link stiffness, damping, rest length and constant pull for ``ps`` at time ``t``."""
        cl = self.cfg.closing
        key = (ps.phase, tuple(ps.locked), tuple(ps.lock_len))
        if key != self._phase_key:
            self._phase_key = key
            self.k[self.sl_cl] = 0.0
            self.c[self.sl_cl] = 0.0
            self.fconst[:] = 0.0
            self.k[self.sl_lock] = 0.0
            self.c[self.sl_lock] = 0.0
            if ps.phase == CLOSING:
                if cl.law == "winch":
                    self.k[self.sl_cl] = cl.stiffness
                    self.c[self.sl_cl] = self.c_closing
                else:
                    self.fconst[self.sl_cl] = np.where(ps.locked, 0.0, cl.pull_force)
                self.k[self.sl_lock] = np.where(ps.locked, cl.lock_stiffness, 0.0)
                self.rest[self.sl_lock] = ps.lock_len
                self.c[self.sl_lock] = np.where(ps.locked, self.c_lock, 0.0)
        if ps.phase == CLOSING and cl.law == "winch":
            self.rest[self.sl_cl] = np.maximum(0.0, ps.seg_len0 - cl.reel_speed * (t - ps.t_close))

    def update_locks(self, ps: PhaseState, x: np.ndarray, force: np.ndarray | None = None) -> None:
        """Lock (for good) every pair closer than ``lock_distance``, or the pairs flagged in ``force``."""
        seg = self.segment_lengths(x)
        new = ~ps.locked & (seg < self.cfg.closing.lock_distance)
        if force is not None:
            new |= ~ps.locked & force
        if new.any():
            ps.locked |= new
            if self.lock_rest == "at_lock":
                ps.lock_len[new] = seg[new]

    def forces(self, y: np.ndarray, t: float, ps: PhaseState, q: np.ndarray | None,
               w: np.ndarray | None, dt: float | None = None) -> np.ndarray:
        """Total force on every node.

        Args:
            y: ``(n_nodes, 6)`` state ``[x | v]``.
            t: time, s (winch rest lengths).
            ps: phase state (thrust in THRUST, closing segments and locks in CLOSING).
            q: target quaternion ``(w, x, y, z)``, body to inertial; None skips contact.
            w: target body rates, rad/s (the surface moves with ``W = R w``).
            dt: step for the friction floor ``v_reg = max(friction_velocity, mu F_n dt / m)``; None uses
                ``friction_velocity`` only (adaptive integrator).

        Returns:
            ``(n_nodes, 3)`` forces, N.
        """
        self.configure_phase(ps, t)
        dy = self.D @ y
        dx = dy[:, :3]
        dx[self.row_tether] -= self.chaser
        dv = dy[:, 3:]
        d = np.sqrt(np.einsum("ij,ij->i", dx, dx))
        ok = d >= 1e-9
        inv_d = np.divide(1.0, d, out=np.zeros_like(d), where=ok)
        ddot = np.einsum("ij,ij->i", dv, dx) * inv_d
        stretch = d - self.rest
        f = self.k * stretch + self.c * ddot
        np.maximum(f, 0.0, out=f)
        f[stretch <= 0.0] = 0.0
        cap = self.cfg.closing.max_tension
        if cap is not None and ps.phase == CLOSING and self.cfg.closing.law == "winch":
            np.minimum(f[self.sl_cl], cap, out=f[self.sl_cl])  # the winch stalls (docs/physics.md)
        f += self.fconst
        f *= inv_d  # zero where d < 1e-9
        fe = dx * f[:, None]
        forces = self.DTneg @ fe
        if ps.phase == THRUST:
            forces[self.mu_idx] += self.thrust
        self.n_contacts = 0
        if q is not None and self.cfg.contact.enabled:
            self._contact(y, q, w, dt, forces)
        return forces

    def _contact(self, y: np.ndarray, q: np.ndarray, w: np.ndarray, dt: float | None,
                 forces: np.ndarray) -> None:
        x = y[:, :3]
        rel = x - self.P
        cand = np.flatnonzero(np.einsum("ij,ij->i", rel, rel) < self.bound2)
        if cand.size == 0:
            return
        rel = rel[cand]
        rot = quat_to_rotmat(q)
        omega = rot @ w
        p = rel @ rot  # p = R^T (x - P), row form
        rho = np.hypot(p[:, 0], p[:, 1])
        a = rho - self.R_cyl
        b = np.abs(p[:, 2]) - self.h_cyl
        sdf = np.hypot(np.maximum(a, 0.0), np.maximum(b, 0.0)) + np.minimum(np.maximum(a, b), 0.0)
        pen = self.radius[cand] - sdf
        hit = pen > 0.0
        if not hit.any():
            return
        idx = cand[hit]
        self.n_contacts = int(idx.size)
        p, rho, a, b, pen, rel = p[hit], rho[hit], a[hit], b[hit], pen[hit], rel[hit]
        on_axis = rho < 1e-9
        safe_rho = np.where(on_axis, 1.0, rho)
        ux = np.where(on_axis, 1.0, p[:, 0] / safe_rho)
        uy = np.where(on_axis, 0.0, p[:, 1] / safe_rho)
        sz = np.where(p[:, 2] >= 0.0, 1.0, -1.0)
        edge = (a > 0.0) & (b > 0.0)
        side = ~edge & (a >= b)
        gx = np.where(side, ux, 0.0)
        gy = np.where(side, uy, 0.0)
        gz = np.where(side, 0.0, sz)
        if edge.any():
            inv = 1.0 / np.hypot(a[edge], b[edge])
            gx[edge] = a[edge] * ux[edge] * inv
            gy[edge] = a[edge] * uy[edge] * inv
            gz[edge] = b[edge] * sz[edge] * inv
        n = np.stack([gx, gy, gz], axis=1) @ rot.T
        v = y[idx, 3:]
        v_rel = v - np.cross(omega, rel)
        v_n = np.einsum("ij,ij->i", v_rel, n)
        v_t = v_rel - v_n[:, None] * n
        m = self.mass[idx]
        tc = self.cfg.contact
        f_n = np.maximum(0.0, tc.stiffness * pen - self.c_contact[idx] * v_n)
        mu = self.mu_fric[idx]
        if dt is None:
            v_reg = tc.friction_velocity
        else:
            v_reg = np.maximum(tc.friction_velocity, mu * f_n * dt / m)
        vt_mag = np.sqrt(np.einsum("ij,ij->i", v_t, v_t))
        scale = -mu * f_n / np.maximum(vt_mag, v_reg)
        forces[idx] += f_n[:, None] * n + scale[:, None] * v_t

    # ------------------------------------------------------------------------------------------------
    def fuel(self, t_on: float, t_close: float) -> float:
        """``G = 4 fuel_rate (t_close - t_on) F``, kg."""
        return 4.0 * self.cfg.mu.fuel_rate * max(0.0, t_close - t_on) * self.F_T

    def close_condition(self, x: np.ndarray) -> bool:
        """The t_close plane trigger on the MUs (all below, or the centroid, per the config)."""
        ms = self.cfg.mission
        plane = self.P[2] - ms.close_offset
        z = x[self.mu_idx, 2]
        if ms.close_trigger == "centroid":
            return bool(z.mean() < plane)
        return bool(np.all(z < plane))

    def open_condition(self, x: np.ndarray) -> bool:
        """The t_open plane on the MU centroid."""
        return bool(x[self.mu_idx, 2].mean() < self.P[2] + self.cfg.mission.open_offset)

    def mechanical_energy(self, y: np.ndarray, ps: PhaseState | None = None, t: float = 0.0) -> float:
        """Kinetic energy plus the potential of the stretched links (tension-only springs), J."""
        if ps is not None:
            self.configure_phase(ps, t)
        v = y[:, 3:]
        ke = 0.5 * float(np.sum(self.mass * np.einsum("ij,ij->i", v, v)))
        dx = (self.D @ y)[:, :3]
        dx[self.row_tether] -= self.chaser
        stretch = np.sqrt(np.einsum("ij,ij->i", dx, dx)) - self.rest
        pe = 0.5 * float(np.sum(self.k * np.where(stretch > 0, stretch, 0.0) ** 2))
        return ke + pe


# ----------------------------------------------------------------------------------------------------
# Helpers shared by both integrators
# ----------------------------------------------------------------------------------------------------
def _result(model: NetModel, y: np.ndarray, ps: PhaseState, *, t_open: float, t_end: float,
            timeout: bool, diverged: bool, truncated: bool, t_on_hit: bool) -> dict[str, Any]:
    cfg = model.cfg
    ms = cfg.mission
    x = y[:, :3]
    locked = int(ps.locked.sum())
    if math.isfinite(ps.t_close):
        fuel = model.fuel(ms.t_on, ps.t_close)
    elif t_on_hit:
        fuel = model.fuel(ms.t_on, t_end)  # thrust still on when the world stopped
    else:
        fuel = 0.0
    out = {
        "t_open": t_open,
        "t_close": ps.t_close,
        "t_end": t_end,
        "fuel": fuel,
        "locked_pairs": locked,
        "never_opened": not math.isfinite(t_open),
        "close_timeout": timeout,
        "diverged": diverged,
        "truncated": truncated,
        "phase": PHASE_NAMES[ps.phase],
        "x_final": x.copy(),
        "v_final": y[:, 3:].copy(),
    }
    out.update(compute_cqi(cfg, x[: model.n_knots], model.knot_mass, model.P, locked, diverged))
    return out


def _snapshot(model: NetModel, y: np.ndarray, t: float, n: int, q: np.ndarray, w: np.ndarray,
              ps: PhaseState, t_open: float, timeout: bool) -> dict[str, Any]:
    return {"t": t, "n": n, "x": y[:, :3].copy(), "v": y[:, 3:].copy(), "q": np.array(q, dtype=float),
            "w": np.array(w, dtype=float), "phase_state": ps.copy(), "t_open": t_open,
            "close_timeout": timeout}


# ----------------------------------------------------------------------------------------------------
# Fixed-step semi-implicit Euler (the kernels' scheme)
# ----------------------------------------------------------------------------------------------------
def _phase_step(model: NetModel, ps: PhaseState, x: np.ndarray, t: float, t_open: float, timeout: bool,
                t_on_hit: bool) -> tuple[float, bool, bool]:
    """The phase machine at the start of a step (fixed-step) or piece (RK23), state x at time t:
    t_open, FREE -> THRUST at t_on, THRUST -> CLOSING at the plane trigger or the timeout (segment
    lengths recorded), locks while closing, DONE at t_close + capture_duration. Updates ``ps``;
    returns (t_open, timeout, t_on_hit)."""
    ms = model.cfg.mission
    if not math.isfinite(t_open) and model.open_condition(x):
        t_open = t
    if ps.phase == FREE and t >= ms.t_on:
        ps.phase = THRUST
        t_on_hit = True
    if ps.phase == THRUST:
        trig = model.close_condition(x)
        if trig or t >= ms.t_on + ms.close_timeout:
            timeout = not trig
            ps.phase = CLOSING
            ps.t_close = t
            ps.seg_len0 = model.segment_lengths(x)
    if ps.phase == CLOSING:
        model.update_locks(ps, x)
        if t >= ps.t_close + ms.capture_duration:
            ps.phase = DONE
    return t_open, timeout, t_on_hit


def simulate_fixed_step(cfg: SimConfig, scenario: np.ndarray, dt: float | None = None,
                        record_dt: float = 0.1, snapshot_times: tuple[float, ...] | list[float] = (), *,
                        t_end: float | None = None, start: dict[str, Any] | None = None,
                        model: NetModel | None = None, lock_rest: str = "at_lock") -> dict[str, Any]:
    """One capture by the kernels' fixed-step scheme, in float64.

    Every step n (``t_n = n dt``), from the state at ``t_n``: divergence check (non-finite or faster than
    ``max_speed``: frozen); t_open (MU centroid below ``Z_D + open_offset``, recorded once); FREE -> THRUST
    at ``t >= t_on``; THRUST -> CLOSING on the close trigger or at ``t >= t_on + close_timeout`` (segment
    lengths recorded); in CLOSING the lock checks (sticky), then DONE at ``t >= t_close +
    capture_duration`` (state frozen, ``t_end = t_n``). Then ``v += dt F/m; x += dt v`` with the forces at
    ``(x_n, v_n, t_n)`` and the target's ``(q_n, w_n)``, advanced by RK4 at ``dt``.

    Args:
        cfg: the config.
        scenario: ``(18,)`` inputs in the table units.
        dt: step, s (default ``cfg.integrator.dt``).
        record_dt: MU trajectory sampling interval, s (rounded to a multiple of dt).
        snapshot_times: full states are stored at the first step with ``t_n >=`` each time.
        t_end: stop at the first step with ``t_n >= t_end`` even if not DONE (``truncated`` flag).
        start: a snapshot (from ``snapshots``) to resume from.
        model: a prebuilt :class:`NetModel` for this cfg and scenario (its initial state may be edited).
        lock_rest: lock-link natural length, ``"at_lock"`` (docs/physics.md) or ``"zero"`` (see
            :class:`NetModel`); ignored when ``model`` is given.

    Returns:
        dict with ``t_open, t_close, t_end, fuel, locked_pairs, V_n, S_n, q_n, cqi, success,
        never_opened, close_timeout, diverged, truncated, x_final (N*N+4, 3), v_final, mu_t (T,),
        mu_traj (T, 4, 3), n_contacts (T,), snapshots (list of dicts), wall_time_s, n_steps, dt``.
    """
    wall0 = time.perf_counter()
    dt = float(cfg.integrator.dt if dt is None else dt)
    model = NetModel(cfg, scenario, lock_rest) if model is None else model
    ms = cfg.mission
    ms2 = cfg.integrator.max_speed ** 2
    if start is None:
        y = model.initial_state()
        n0 = 0
        ps = PhaseState()
        t_open = math.nan
        timeout = False
        q_init, w_init = model.q0, model.w0
    else:
        y = np.concatenate([start["x"], start["v"]], axis=1)
        n0 = int(round(float(start["t"]) / dt))
        ps = start["phase_state"].copy()
        t_open = float(start["t_open"])
        timeout = bool(start["close_timeout"])
        q_init, w_init = start["q"], start["w"]
    t_stop = ms.t_max + 2 * dt if t_end is None else float(t_end)
    n_max = int(math.ceil(t_stop / dt)) + 2 - n0
    qs, ws = target_rotation_rk4(q_init, w_init, model.inertia, dt, max(n_max, 1))
    rec_every = max(1, int(round(record_dt / dt)))
    snaps_pending = sorted(float(s) for s in snapshot_times)
    snapshots: list[dict[str, Any]] = []
    mu_t, mu_traj, n_con = [], [], []
    x = y[:, :3]
    v = y[:, 3:]
    inv_m = model.inv_mass[:, None]
    diverged = truncated = False
    t_on_hit = ps.phase != FREE
    n = n0
    while True:
        t = n * dt
        k = n - n0
        vmax2 = float(np.max(np.einsum("ij,ij->i", v, v)))
        if not vmax2 <= ms2 or not np.all(np.isfinite(x)):
            diverged = True
            break
        t_open, timeout, t_on_hit = _phase_step(model, ps, x, t, t_open, timeout, t_on_hit)
        while snaps_pending and t >= snaps_pending[0]:
            snaps_pending.pop(0)
            snapshots.append(_snapshot(model, y, t, n, qs[k], ws[k], ps, t_open, timeout))
        record = n % rec_every == 0
        if record:
            mu_t.append(t)
            mu_traj.append(x[model.mu_idx].copy())
        if ps.phase == DONE:
            break
        if t >= t_stop or k >= n_max:
            truncated = True
            break
        f = model.forces(y, t, ps, qs[k], ws[k], dt)
        if record:
            n_con.append(model.n_contacts)
        f *= inv_m
        f *= dt
        v += f
        x += dt * v
        n += 1
    t_final = n * dt
    if len(n_con) < len(mu_t):
        n_con.append(model.n_contacts)
    out = _result(model, y, ps, t_open=t_open, t_end=t_final, timeout=timeout, diverged=diverged,
                  truncated=truncated, t_on_hit=t_on_hit)
    out.update({
        "mu_t": np.array(mu_t),
        "mu_traj": np.array(mu_traj).reshape(-1, 4, 3),
        "n_contacts": np.array(n_con, dtype=int),
        "snapshots": snapshots,
        "q_final": qs[n - n0].copy(),
        "w_final": ws[n - n0].copy(),
        "n_steps": n - n0,
        "dt": dt,
        "integrator": "semi-implicit Euler (float64)",
        "wall_time_s": time.perf_counter() - wall0,
    })
    return out


# ----------------------------------------------------------------------------------------------------
# Adaptive Bogacki-Shampine 3(2) (scipy RK23)
# ----------------------------------------------------------------------------------------------------
class _Counter:
    """A never-firing event that counts the accepted steps (solve_ivp calls every event once per step)."""

    terminal = False
    direction = 0.0

    def __init__(self):
        self.calls = 0

    def __call__(self, t: float, y: np.ndarray) -> float:
        self.calls += 1
        return 1.0


def simulate_rk23(cfg: SimConfig, scenario: np.ndarray, rtol: float = 1e-6, atol: float = 1e-9,
                  max_step: float | None = None, t_end: float | None = None, *,
                  record_dt: float = 0.1, start: dict[str, Any] | None = None,
                  model: NetModel | None = None, first_step: float | None = None,
                  lock_rest: str = "at_lock") -> dict[str, Any]:
    """One capture by ``solve_ivp(method="RK23")`` on the continuous equations.

    State: node positions and velocities, the target quaternion and body rates. Integrated piecewise:
    FREE up to ``t_on``; THRUST up to the close-trigger event (``max z_MU - (Z_D - close_offset)`` or the
    centroid's, crossing downward) or ``t_on + close_timeout``; CLOSING up to ``t_close +
    capture_duration``, restarted at every lock event (``|x_a - x_b| - lock_distance`` crossing downward).
    t_open is a non-terminal event on the MU centroid, divergence a terminal event on the top speed.
    Contact friction uses the fixed ``friction_velocity`` (no step-dependent floor).

    Args:
        cfg: the config.
        scenario: ``(18,)`` inputs in the table units.
        rtol: relative tolerance.
        atol: absolute tolerance.
        max_step: largest step, s (default unbounded).
        t_end: stop at this time even if the capture is not over (``truncated`` flag).
        record_dt: MU trajectory sampling interval, s (via ``t_eval``).
        start: a snapshot (from :func:`simulate_fixed_step`) to start from.
        model: a prebuilt :class:`NetModel`.
        lock_rest: lock-link natural length (see :class:`NetModel`); ignored when ``model`` is given.
        first_step: initial step of every piece (default: solve_ivp's choice).

    Returns:
        the same dict as :func:`simulate_fixed_step` plus ``nfev``, ``n_steps`` (accepted steps),
        ``n_pieces``.
    """
    wall0 = time.perf_counter()
    model = NetModel(cfg, scenario, lock_rest) if model is None else model
    ms = cfg.mission
    nn = model.n_nodes
    ny = 6 * nn
    max_step = np.inf if max_step is None else float(max_step)
    if start is None:
        y0 = np.concatenate([model.initial_state().ravel(), model.q0, model.w0])
        t0 = 0.0
        ps = PhaseState()
        t_open = math.nan
        timeout = False
    else:
        y0 = np.concatenate([np.concatenate([start["x"], start["v"]], axis=1).ravel(), start["q"],
                             start["w"]])
        t0 = float(start["t"])
        ps = start["phase_state"].copy()
        t_open = float(start["t_open"])
        timeout = bool(start["close_timeout"])
    t_stop = ms.t_max + 1e-9 if t_end is None else float(t_end)
    inertia = model.inertia
    mu_idx = model.mu_idx
    counter = _Counter()
    nfev = [0]
    inv_m = model.inv_mass[:, None]
    ms2 = cfg.integrator.max_speed ** 2

    def rhs(t: float, yy: np.ndarray) -> np.ndarray:
        nfev[0] += 1
        y = yy[:ny].reshape(nn, 6)
        q = yy[ny:ny + 4]
        w = yy[ny + 4:]
        dq, dw = _rot_rhs(tuple(q), tuple(w), inertia)
        f = model.forces(y, t, ps, q, w, None)
        out = np.empty_like(yy)
        o = out[:ny].reshape(nn, 6)
        o[:, :3] = y[:, 3:]
        np.multiply(f, inv_m, out=o[:, 3:])
        out[ny:ny + 4] = dq
        out[ny + 4:] = dw
        return out

    def xs(yy: np.ndarray) -> np.ndarray:
        return yy[:ny].reshape(nn, 6)[:, :3]

    def ev_open(t: float, yy: np.ndarray) -> float:
        return float(xs(yy)[mu_idx, 2].mean() - (model.P[2] + ms.open_offset))

    ev_open.terminal = False
    ev_open.direction = -1.0

    def ev_close(t: float, yy: np.ndarray) -> float:
        z = xs(yy)[mu_idx, 2]
        zz = z.mean() if ms.close_trigger == "centroid" else z.max()
        return float(zz - (model.P[2] - ms.close_offset))

    ev_close.terminal = True
    ev_close.direction = -1.0

    def ev_div(t: float, yy: np.ndarray) -> float:
        v = yy[:ny].reshape(nn, 6)[:, 3:]
        val = float(np.max(np.einsum("ij,ij->i", v, v))) - ms2
        return val if math.isfinite(val) else 1.0

    ev_div.terminal = True
    ev_div.direction = 1.0

    def make_lock(s: int):
        a, b = model.pair_a[s], model.pair_b[s]

        def ev(t: float, yy: np.ndarray) -> float:
            x = xs(yy)
            return float(np.linalg.norm(x[b] - x[a]) - cfg.closing.lock_distance)

        ev.terminal = True
        ev.direction = -1.0
        return ev

    lock_events = [make_lock(s) for s in range(12)]
    rec_grid = np.arange(0.0, t_stop + 0.5 * record_dt, record_dt)
    mu_t: list[float] = []
    mu_traj: list[np.ndarray] = []
    if _on_grid(t0, record_dt):
        mu_t.append(t0)
        mu_traj.append(xs(y0)[mu_idx].copy())
    t = t0
    y = y0
    diverged = truncated = False
    t_on_hit = ps.phase != FREE
    n_pieces = 0
    status_fail = None

    while True:
        x = xs(y)
        # phase switches at the start of a piece (state at t)
        t_open, timeout, t_on_hit = _phase_step(model, ps, x, t, t_open, timeout, t_on_hit)
        if ps.phase == DONE:
            break
        if t >= t_stop:
            truncated = True
            break
        # piece end and events
        if ps.phase == FREE:
            t_b = ms.t_on
        elif ps.phase == THRUST:
            t_b = ms.t_on + ms.close_timeout
        else:
            t_b = ps.t_close + ms.capture_duration
        t_b = min(t_b, t_stop)
        events = [counter, ev_div]
        i_open = i_close = -1
        if not math.isfinite(t_open):
            i_open = len(events)
            events.append(ev_open)
        if ps.phase == THRUST:
            i_close = len(events)
            events.append(ev_close)
        lock_ids = []
        if ps.phase == CLOSING:
            for s in range(12):
                if not ps.locked[s]:
                    lock_ids.append((len(events), s))
                    events.append(lock_events[s])
        te = np.append(rec_grid[(rec_grid > t) & (rec_grid < t_b)], t_b)
        kw = {} if first_step is None else {"first_step": first_step}
        sol = solve_ivp(rhs, (t, t_b), y, method="RK23", t_eval=te, events=events, rtol=rtol, atol=atol,
                        max_step=max_step, **kw)
        n_pieces += 1
        # with t_eval and a terminal event before its first point, SciPy returns an empty list
        sol.y = np.asarray(sol.y, dtype=float).reshape(len(y), -1)
        for tt, yy in zip(sol.t, sol.y.T, strict=True):
            if _on_grid(tt, record_dt):
                mu_t.append(tt)
                mu_traj.append(xs(yy)[mu_idx].copy())
        if sol.status == -1:
            status_fail = sol.message
            diverged = True
            y = sol.y[:, -1] if sol.y.shape[1] else y
            break
        if i_open >= 0 and sol.t_events[i_open].size:
            t_open = float(sol.t_events[i_open][0])
        if sol.t_events[1].size:
            diverged = True
            t = float(sol.t_events[1][0])
            y = sol.y_events[1][0]
            break
        if sol.status == 1:  # a terminal event
            fired = [(float(sol.t_events[i][0]), i) for i in range(len(events))
                     if events[i].terminal and sol.t_events[i].size]
            t_ev, i_ev = min(fired)
            t = t_ev
            y = sol.y_events[i_ev][0].copy()
            if i_ev == i_close:
                timeout = False
                ps.phase = CLOSING
                ps.t_close = t
                ps.seg_len0 = model.segment_lengths(xs(y))
            hit = np.zeros(12, dtype=bool)
            for i, s in lock_ids:
                if sol.t_events[i].size and float(sol.t_events[i][0]) <= t_ev:
                    hit[s] = True
            model.update_locks(ps, xs(y), force=hit)
        else:
            t = t_b
            y = sol.y[:, -1].copy()
    yn = y[:ny].reshape(nn, 6)
    out = _result(model, yn, ps, t_open=t_open, t_end=t, timeout=timeout, diverged=diverged,
                  truncated=truncated, t_on_hit=t_on_hit)
    out.update({
        "mu_t": np.array(mu_t),
        "mu_traj": np.array(mu_traj).reshape(-1, 4, 3),
        "snapshots": [],
        "q_final": y[ny:ny + 4] / np.linalg.norm(y[ny:ny + 4]),
        "w_final": y[ny + 4:].copy(),
        "nfev": nfev[0],
        "n_steps": counter.calls - n_pieces,
        "n_pieces": n_pieces,
        "solver_message": status_fail,
        "integrator": "scipy solve_ivp RK23",
        "wall_time_s": time.perf_counter() - wall0,
    })
    return out


def _on_grid(t: float, step: float) -> bool:
    r = t / step
    return abs(r - round(r)) < 1e-7
