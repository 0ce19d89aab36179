"""Optional baseline: the paper's own stack, JAX + diffrax ``Bosh3`` (Bogacki-Shampine 3(2), adaptive).

The paper's simulator integrated the tether-net capture with diffrax's Bosh3 and took 6-15 minutes per
scenario. This module integrates the SAME float64 continuous equations as
:func:`benchmarks.baselines.reference.simulate_rk23` (SciPy's RK23 is the same Bogacki-Shampine 3(2)
pair), so the two adaptive solvers can be compared step for step and against warpnet's fixed-step
kernels. The model (topology, masses, link stiffness and damping, contact parameters, target inertia,
thrust vectors, initial state) is taken from :class:`~benchmarks.baselines.reference.NetModel`; only the
right-hand side is re-expressed in ``jax.numpy`` (docs/physics.md):

* links: tension-only Kelvin-Voigt ``f = max(0, k (d - l) + c d_dot)`` for ``d > l`` (net threads,
  corner threads, the main tether to the fixed chaser point, which enters as a pseudo-node at rest);
* thrust: ``F_m`` on MU m while ``t_on <= t`` (the window is split at ``t_on``, as RK23's pieces are);
* contact of every node (knots and MUs) with the rotating capped cylinder: penalty
  ``F_n = max(0, k_c pen - c_i v_n)`` along the SDF normal, regularised Coulomb friction
  ``F_t = -mu F_n v_t / max(|v_t|, friction_velocity)`` (the adaptive solver's law: no step-derived
  floor), ``v_rel`` relative to the moving surface ``W x (x - P)``;
* the target's torque-free rotation (quaternion and body rates, Euler's equations) inside the ODE
  state, exactly as in ``simulate_rk23``: ``y = [(n_nodes, 6) [x | v] row-major | q (4) | w (3)]``,
  so the error norm (RMS over all components, ``atol + rtol max(|y_n|, |y_n+1|)``) is the same vector
  norm as SciPy's.

* CLOSING: the 12 winch segments (natural length reeled in from its value at t_close, tension capped at
  the stall tension; or the constant-force law) and the lock links of the locked pairs; each lock is a
  terminal diffrax event (the smallest ``|x_b - x_a| - lock_distance`` of the unlocked pairs crossing
  zero) that restarts the solve with the pair locked, as ``simulate_rk23`` restarts at its lock events.
  A THRUST window goes on in CLOSING at the close trigger (a terminal event with a Newton root find on
  the dense output); a window may also start from a CLOSING snapshot.

Left out: the close timeout (a FREE or THRUST window must end before ``t_on + close_timeout``), DONE
(a CLOSING window must end by ``t_close + capture_duration``), the t_open record and the max-speed
divergence event.

Measured on this project's 2-core CPU (``python -m benchmarks -k rk23_jax --repeats 1``,
``benchmarks/results/cpu_rk23_jax_session7.json``; one XLA thread, the other core shared with other
work): wall seconds per simulated second, JAX Bosh3 / SciPy RK23, both rtol 1e-6, atol 1e-9: 0.32 / 1.30
(0-2 s from the packed net), 34 / 117 (10.0-10.2 s, taut open net), 54 / 305 (18.7-18.8 s, in contact),
95 / 587 (19.5-19.6 s, closing), so 4.0x, 3.5x, 5.6x and 6.2x; compile about 2-3 s once. The step
sequences are nearly the same (29,233 against 30,990 accepted steps in the taut window), so the gain is
per right-hand side, not per step. Weighted like a capture (1 s slack, 17 s taut, 0.3 s contact, 10 s
closing) that is ~26 min per scenario with JAX and ~2.2 h with SciPy; the paper reports 6-15 min for its
JAX + diffrax simulator.

Agreement with ``simulate_rk23`` (tests/test_baseline_jax.py gives the tolerances and why): the
right-hand sides agree to 2e-11 of the largest acceleration; final positions to 2e-16 m over the
ballistic 0-0.5 s, 4e-5 m over 0-1 s (9e-8 m at rtol 1e-8), 1.3e-6 m over 0.01 s of taut net, 4e-6 m
over 0.01 s in contact, 2e-6 m over 0.01 s of closing with lock events (the same locks), 2.4e-5 m over
0.01 s of the capture's real closing phase (in contact, the benchmark's short window). Longer windows
do not compare pointwise: the unfolding net is chaotic from ~1.3 s
(two tolerances of the same solver differ by 6 mm at 1.5 s) and so is the taut net (4 mm after 0.2 s).

Without jax/diffrax the module still imports: :data:`AVAILABLE` is False and :data:`IMPORT_ERROR` says
why; :func:`simulate_window` raises ``ImportError`` with that message. Importing it turns on
``jax_enable_x64`` for the whole process.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from benchmarks.baselines.reference import (
    CLOSING,
    DONE,
    FREE,
    THRUST,
    NetModel,
    PhaseState,
    SimConfig,
    _rot_rhs,
)

try:  # optional dependency: pip install "warpnet[jax]"
    import jax

    jax.config.update("jax_enable_x64", True)
    import diffrax
    import jax.numpy as jnp
    import optimistix as optx

    AVAILABLE = True
    IMPORT_ERROR: str | None = None
except ImportError as _exc:  # pragma: no cover - exercised only without jax
    jax = jnp = diffrax = optx = None
    AVAILABLE = False
    IMPORT_ERROR = f"jax/diffrax not installed ({_exc}); install with: pip install 'warpnet[jax]'"

__all__ = ["AVAILABLE", "IMPORT_ERROR", "JaxNet", "simulate_window", "start_from_state"]


def _require() -> None:
    if not AVAILABLE:
        raise ImportError(IMPORT_ERROR)


def _rotmat(q):
    """Rotation matrix (body to inertial) of ``q = (w, x, y, z)``, normalised here (as the reference)."""
    q = q / jnp.sqrt(jnp.sum(q * q))
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


class JaxNet:
    """The jitted right-hand side and Bosh3 solve of one :class:`NetModel` (one world).

    Args:
        model: the reference model (its FREE/THRUST link table ``k0, c0, rest0`` is used).
        max_steps: diffrax's step budget per piece (accepted + rejected).

    The step-size controller is diffrax's default PID (``pcoeff = 0, icoeff = 1``: plain I control,
    safety 0.9, factors in [0.2, 10]) with Bosh3's error order 3, i.e. the same update
    ``h *= 0.9 err^(-1/3)`` as SciPy's RK23. The tolerances are traced inputs of the compiled solve,
    so one compilation serves every ``(rtol, atol, t0, t1, y0)``.
    """

    def __init__(self, model: NetModel, max_steps: int = 4_000_000):
        _require()
        self.model = model
        self.max_steps = int(max_steps)
        cfg = model.cfg
        nn = model.n_nodes
        self.nn, self.ny = nn, 6 * nn
        # links active before CLOSING (closing segments and lock links carry k = c = 0 there)
        active = (model.k0 != 0.0) | (model.c0 != 0.0)
        li = model.link_i.copy()
        li[model.row_tether] = nn  # the tether's other end: the chaser, a pseudo-node at rest
        li, lj = li[active], model.link_j[active]
        self._li, self._lj = jnp.asarray(li), jnp.asarray(lj)
        self._lj_sorted = bool(np.all(np.diff(lj) >= 0))
        self._rest = jnp.asarray(model.rest0[active])
        self._k = jnp.asarray(model.k0[active])
        self._c = jnp.asarray(model.c0[active])
        self._chaser6 = jnp.asarray(np.concatenate([model.chaser, np.zeros(3)]))[None, :]
        self._inv_m = jnp.asarray(model.inv_mass)[:, None]
        self._mu_idx = jnp.asarray(model.mu_idx)
        self._thrust = jnp.asarray(model.thrust)
        self._P = jnp.asarray(model.P)
        self._radius = jnp.asarray(model.radius)
        self._mu_fric = jnp.asarray(model.mu_fric)
        self._c_contact = jnp.asarray(model.c_contact)
        self._contact = bool(cfg.contact.enabled)
        self._kc = float(cfg.contact.stiffness)
        self._v_reg = float(cfg.contact.friction_velocity)
        self._inertia = tuple(float(a) for a in model.inertia)
        ms = cfg.mission
        self._plane = float(model.P[2] - ms.close_offset)
        self._centroid = ms.close_trigger == "centroid"
        # CLOSING: the 12 segments (anchor pair s, s + 1) and their lock links (reference rows sl_cl,
        # sl_lock); the phase state (t_close, segment lengths at t_close, lock flags, lock lengths) is a
        # traced input of the closing solve
        cl = cfg.closing
        self._pa, self._pb = jnp.asarray(model.pair_a), jnp.asarray(model.pair_b)
        self._winch = cl.law == "winch"
        self._k_seg, self._c_seg = float(cl.stiffness), jnp.asarray(model.c_closing)
        self._reel, self._pull = float(cl.reel_speed), float(cl.pull_force)
        self._cap = None if cl.max_tension is None else float(cl.max_tension)
        self._k_lock, self._c_lock = float(cl.lock_stiffness), jnp.asarray(model.c_lock)
        self._lock_d = float(cl.lock_distance)
        self._solve = jax.jit(self._solve_impl)
        self._solve_closing = jax.jit(self._solve_closing_impl)

    # ------------------------------------------------------------------------------------------------
    def forces(self, y, q, w, thrust_on):
        """Total force on every node, ``(n_nodes, 3)``, of the node state ``y = (n_nodes, 6) [x | v]``
        (the reference's ``NetModel.forces`` with ``dt=None``; ``thrust_on`` 1.0 in THRUST, 0.0 in FREE)."""
        nn = self.nn
        x, v = y[:, :3], y[:, 3:]
        ya = jnp.concatenate([y, self._chaser6], axis=0)
        dy = ya[self._lj] - ya[self._li]  # one gather of [x | v] per end
        dx, dv = dy[:, :3], dy[:, 3:]
        d = jnp.sqrt(jnp.sum(dx * dx, axis=1))
        ok = d >= 1e-9
        inv_d = jnp.where(ok, 1.0 / jnp.where(ok, d, 1.0), 0.0)
        ddot = jnp.sum(dv * dx, axis=1) * inv_d
        stretch = d - self._rest
        f = jnp.maximum(self._k * stretch + self._c * ddot, 0.0)
        f = jnp.where(stretch <= 0.0, 0.0, f)
        fe = dx * (f * inv_d)[:, None]
        # scatter -f e to j and +f e to i (segment sums: measured faster than .at[].add on XLA:CPU)
        force = (jax.ops.segment_sum(fe, self._li, nn + 1)
                 - jax.ops.segment_sum(fe, self._lj, nn + 1, indices_are_sorted=self._lj_sorted))[:nn]
        force = force.at[self._mu_idx].add(thrust_on * self._thrust)
        if self._contact:
            force = force + self._contact_forces(x, v, q, w)
        return force

    def _contact_forces(self, x, v, q, w):
        rot = _rotmat(q)
        omega = rot @ w
        rel = x - self._P
        # p = R^T (x - P) row by row; 3x3 products written out (XLA:CPU's dot is slow at this size)
        p = rel[:, 0:1] * rot[0] + rel[:, 1:2] * rot[1] + rel[:, 2:3] * rot[2]
        rho = jnp.sqrt(p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1])
        a = rho - self.model.R_cyl
        b = jnp.abs(p[:, 2]) - self.model.h_cyl
        ap, bp = jnp.maximum(a, 0.0), jnp.maximum(b, 0.0)
        sdf = jnp.sqrt(ap * ap + bp * bp) + jnp.minimum(jnp.maximum(a, b), 0.0)
        pen = self._radius - sdf
        hit = pen > 0.0
        on_axis = rho < 1e-9
        safe_rho = jnp.where(on_axis, 1.0, rho)
        ux = jnp.where(on_axis, 1.0, p[:, 0] / safe_rho)
        uy = jnp.where(on_axis, 0.0, p[:, 1] / safe_rho)
        sz = jnp.where(p[:, 2] >= 0.0, 1.0, -1.0)
        edge = (a > 0.0) & (b > 0.0)
        side = ~edge & (a >= b)
        hab = jnp.where(edge, jnp.sqrt(a * a + b * b), 1.0)
        gx = jnp.where(edge, a * ux / hab, jnp.where(side, ux, 0.0))
        gy = jnp.where(edge, a * uy / hab, jnp.where(side, uy, 0.0))
        gz = jnp.where(edge, b * sz / hab, jnp.where(side, 0.0, sz))
        n = gx[:, None] * rot[:, 0] + gy[:, None] * rot[:, 1] + gz[:, None] * rot[:, 2]  # R g
        v_rel = v - jnp.cross(omega, rel)
        v_n = jnp.sum(v_rel * n, axis=1)
        v_t = v_rel - v_n[:, None] * n
        f_n = jnp.maximum(0.0, self._kc * pen - self._c_contact * v_n)
        vt_mag = jnp.sqrt(jnp.sum(v_t * v_t, axis=1))
        scale = -self._mu_fric * f_n / jnp.maximum(vt_mag, self._v_reg)
        fc = f_n[:, None] * n + scale[:, None] * v_t
        return jnp.where(hit[:, None], fc, 0.0)

    def _unpack(self, yy):
        ny = self.ny
        return yy[:ny].reshape(self.nn, 6), yy[ny:ny + 4], yy[ny + 4:]

    def _dydt(self, y, q, w, force):
        """The flat ``dy/dt``: node velocities and accelerations, quaternion kinematics, Euler."""
        dq, dw = _rot_rhs((q[0], q[1], q[2], q[3]), (w[0], w[1], w[2]), self._inertia)
        acc = force * self._inv_m
        return jnp.concatenate([jnp.concatenate([y[:, 3:], acc], axis=1).reshape(-1), jnp.stack(dq),
                                jnp.stack(dw)])

    def rhs(self, t, yy, thrust_on):
        """``dy/dt`` of the flat state ``[(n_nodes, 6) | q | w]`` in FREE or THRUST."""
        y, q, w = self._unpack(yy)
        return self._dydt(y, q, w, self.forces(y, q, w, thrust_on))

    def closing_forces(self, y, t, closing):
        """Forces of the closing segments and lock links in CLOSING (the reference's rows sl_cl and
        sl_lock): ``closing = (t_close, seg_len0 (12), locked (12, 1.0 or 0.0), lock_len (12))``."""
        t_close, seg0, locked, lock_len = closing
        x, v = y[:, :3], y[:, 3:]
        dx = x[self._pb] - x[self._pa]
        dv = v[self._pb] - v[self._pa]
        d = jnp.sqrt(jnp.sum(dx * dx, axis=1))
        ok = d >= 1e-9
        inv_d = jnp.where(ok, 1.0 / jnp.where(ok, d, 1.0), 0.0)
        ddot = jnp.sum(dv * dx, axis=1) * inv_d
        if self._winch:  # natural length reeled in from seg_len0, tension capped at the stall tension
            stretch = d - jnp.maximum(0.0, seg0 - self._reel * (t - t_close))
            f = jnp.maximum(self._k_seg * stretch + self._c_seg * ddot, 0.0)
            f = jnp.where(stretch <= 0.0, 0.0, f)
            if self._cap is not None:
                f = jnp.minimum(f, self._cap)
        else:  # constant pull on every unlocked pair
            f = jnp.where(locked > 0.5, 0.0, self._pull)
        on = locked > 0.5
        stretch_l = d - lock_len
        k_l, c_l = jnp.where(on, self._k_lock, 0.0), jnp.where(on, self._c_lock, 0.0)
        fl = jnp.maximum(k_l * stretch_l + c_l * ddot, 0.0)
        fl = jnp.where(stretch_l <= 0.0, 0.0, fl)
        fe = dx * ((f + fl) * inv_d)[:, None]
        return jnp.zeros((self.nn, 3)).at[self._pa].add(fe).at[self._pb].add(-fe)

    def rhs_closing(self, t, yy, closing):
        """``dy/dt`` in CLOSING (no thrust; closing segments and lock links added)."""
        y, q, w = self._unpack(yy)
        return self._dydt(y, q, w, self.forces(y, q, w, 0.0) + self.closing_forces(y, t, closing))

    def _lock_cond(self, t, y, args, **kwargs):
        """Lock event (CLOSING): the smallest ``|x_b - x_a| - lock_distance`` over the unlocked pairs."""
        x = y[:self.ny].reshape(self.nn, 6)[:, :3]
        d = jnp.sqrt(jnp.sum((x[self._pb] - x[self._pa]) ** 2, axis=1))
        return jnp.min(jnp.where(args[2] > 0.5, 1.0e3, d - self._lock_d))

    def _bosh3(self, rhs, cond, y0, t0, t1, args, rtol, atol):
        """One adaptive Bosh3 piece ending at t1 or at the terminal event ``cond`` (downcrossing, Newton
        root find on the dense output)."""
        event = diffrax.Event(cond, root_finder=optx.Newton(rtol=1e-12, atol=1e-12), direction=False)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(rhs), diffrax.Bosh3(), t0, t1, None, y0, args=args,
            saveat=diffrax.SaveAt(t1=True),
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
            event=event, max_steps=self.max_steps, throw=False)
        return (sol.ys[-1], sol.ts[-1], sol.stats["num_accepted_steps"], sol.stats["num_rejected_steps"],
                sol.result == diffrax.RESULTS.successful, sol.result == diffrax.RESULTS.event_occurred,
                sol.result == diffrax.RESULTS.max_steps_reached)

    def _solve_impl(self, y0, t0, t1, thrust_on, rtol, atol):
        return self._bosh3(self.rhs, self._close_cond, y0, t0, t1, thrust_on, rtol, atol)

    def _solve_closing_impl(self, y0, t0, t1, closing, rtol, atol):
        return self._bosh3(self.rhs_closing, self._lock_cond, y0, t0, t1, closing, rtol, atol)

    @staticmethod
    def _piece(out, event_name: str) -> dict[str, Any]:
        y, t, acc, rej, ok, ev, mx = jax.block_until_ready(out)
        result = ("successful" if bool(ok) else event_name if bool(ev)
                  else "max_steps reached" if bool(mx) else "solver failure (diffrax)")
        return {"y": np.asarray(y), "t": float(t), "n_accepted": int(acc), "n_rejected": int(rej),
                "ok": bool(ok), "event": bool(ev), "result": result}

    def solve(self, y0: np.ndarray, t0: float, t1: float, thrust_on: bool, rtol: float = 1e-6,
              atol: float = 1e-9) -> dict[str, Any]:
        """One FREE or THRUST piece ``[t0, t1]`` (jitted; the first call of a :class:`JaxNet` compiles),
        ending early at the close trigger."""
        f64 = jnp.float64
        return self._piece(self._solve(jnp.asarray(y0, dtype=f64), f64(t0), f64(t1),
                                       f64(1.0 if thrust_on else 0.0), f64(rtol), f64(atol)), "close trigger")

    def solve_closing(self, y0: np.ndarray, t0: float, t1: float, ps: PhaseState, rtol: float = 1e-6,
                      atol: float = 1e-9) -> dict[str, Any]:
        """One CLOSING piece ``[t0, t1]`` with the locks of ``ps``, ending early at the next lock event."""
        f64 = jnp.float64
        closing = (f64(ps.t_close), jnp.asarray(ps.seg_len0, dtype=f64),
                   jnp.asarray(ps.locked, dtype=f64), jnp.asarray(ps.lock_len, dtype=f64))
        return self._piece(self._solve_closing(jnp.asarray(y0, dtype=f64), f64(t0), f64(t1), closing,
                                               f64(rtol), f64(atol)), "lock")

    def _close_cond(self, t, y, args, **kwargs):
        """Close trigger (THRUST only): positive above the plane; a FREE piece gets a constant 1."""
        z = y[:self.ny].reshape(self.nn, 6)[self.model.mu_idx, 2]
        zz = jnp.mean(z) if self._centroid else jnp.max(z)
        return jnp.where(args > 0.5, zz - self._plane, 1.0)


def start_from_state(model: NetModel, x: np.ndarray, v: np.ndarray, q: np.ndarray, w: np.ndarray,
                     t: float, phase: int = FREE) -> dict[str, Any]:
    """A start snapshot in :func:`reference.simulate_fixed_step`'s format (for both adaptive solvers)."""
    ps = PhaseState()
    ps.phase = phase
    return {"t": float(t), "n": 0, "x": np.array(x, float), "v": np.array(v, float),
            "q": np.array(q, float), "w": np.array(w, float), "phase_state": ps, "t_open": math.nan,
            "close_timeout": False}


def simulate_window(cfg: SimConfig, scenario: np.ndarray, t0: float | None = None, t1: float = 0.5,
                    rtol: float = 1e-6, atol: float = 1e-9, y0: np.ndarray | dict | None = None, *,
                    model: NetModel | None = None, net: JaxNet | None = None, timed: bool = True,
                    max_steps: int = 4_000_000) -> dict[str, Any]:
    """Integrate one world over ``[t0, t1]`` with diffrax Bosh3 + PID step control.

    Args:
        cfg: the config.
        scenario: ``(18,)`` inputs in the table units.
        t0: start time, s (default: the snapshot's ``t``, else 0).
        t1: end time, s; must not reach ``t_on + close_timeout`` (closing is not modelled).
        rtol, atol: tolerances (those of ``simulate_rk23``'s defaults).
        y0: None (the packed initial state), a flat state ``[(n_nodes, 6) | q | w]``, or a snapshot dict
            (``x, v, q, w, t, phase_state``: from ``simulate_fixed_step(snapshot_times=...)`` or
            :func:`start_from_state`).
        model: a prebuilt :class:`NetModel` (default: built from cfg and scenario).
        net: a prebuilt :class:`JaxNet` (reuses its compiled solve; its max_steps applies).
        timed: run the window twice: ``first_call_s`` (trace + compile + run), ``run_s`` (the second,
            compiled, call) and ``compile_s = first_call_s - run_s`` (about 0 when ``net`` was compiled
            by an earlier call); otherwise once (``first_call_s``).
        max_steps: diffrax's step budget per piece (when ``net`` is built here).

    Returns:
        dict with ``x_final (n_nodes, 3), v_final, q_final, w_final, y_final, t_end, n_accepted,
        n_rejected, n_pieces, closing_reached, result, first_call_s, run_s, compile_s, n_contacts_end``.
    """
    _require()
    model = (net.model if net is not None else NetModel(cfg, scenario)) if model is None else model
    net = JaxNet(model, max_steps) if net is None else net
    ms = cfg.mission
    nn = model.n_nodes
    phase = FREE
    ps0 = PhaseState()
    if y0 is None:
        y = np.concatenate([model.initial_state().ravel(), model.q0, model.w0])
        t0 = 0.0 if t0 is None else float(t0)
    elif isinstance(y0, dict):
        y = np.concatenate([np.concatenate([y0["x"], y0["v"]], axis=1).ravel(), y0["q"], y0["w"]])
        t0 = float(y0["t"]) if t0 is None else float(t0)
        ps0 = y0["phase_state"].copy()
        phase = ps0.phase
    else:
        y = np.asarray(y0, dtype=float).reshape(-1)
        t0 = 0.0 if t0 is None else float(t0)
        phase = THRUST if t0 >= ms.t_on else FREE
    ps0.phase = phase
    if y.shape != (6 * nn + 7,):
        raise ValueError(f"state must have {6 * nn + 7} entries; got {y.shape}")
    if phase == DONE:
        raise ValueError("the window starts in DONE: nothing to integrate")
    if phase != CLOSING and t1 >= ms.t_on + ms.close_timeout:
        raise ValueError(f"t1 = {t1} reaches the close timeout t_on + close_timeout = "
                         f"{ms.t_on + ms.close_timeout}: the timeout switch to CLOSING is not modelled")
    if phase == CLOSING and t1 > ps0.t_close + ms.capture_duration:
        raise ValueError(f"t1 = {t1} is past t_end = t_close + capture_duration = "
                         f"{ps0.t_close + ms.capture_duration}")
    if not t1 > t0:
        raise ValueError(f"need t1 > t0; got [{t0}, {t1}]")
    pieces = []
    if phase != CLOSING:
        pieces = [(t0, min(t1, ms.t_on), False)] if t0 < ms.t_on else []
        if t1 > ms.t_on:
            pieces.append((max(t0, ms.t_on), t1, True))

    def closing_phase(yy, tt, ps, acc, rej):
        """CLOSING from (yy, tt) to t1 (at most t_end), one piece per lock event."""
        t_stop = min(t1, ps.t_close + ms.capture_duration)
        result, n = "successful", 0
        while tt < t_stop:
            # locks at a piece's start, as reference._phase_step
            model.update_locks(ps, yy[:6 * nn].reshape(nn, 6)[:, :3])
            r = net.solve_closing(yy, tt, t_stop, ps, rtol, atol)
            n += 1
            yy, tt = r["y"], r["t"]
            acc += r["n_accepted"]
            rej += r["n_rejected"]
            if not (r["ok"] or r["event"]):
                return yy, tt, acc, rej, r["result"], n
            if r["event"]:  # the pair that crossed lock_distance, and any other already closer
                x = yy[:6 * nn].reshape(nn, 6)[:, :3]
                gap = np.where(ps.locked, np.inf, model.segment_lengths(x) - cfg.closing.lock_distance)
                model.update_locks(ps, x, force=np.arange(12) == int(np.argmin(gap)))
        return yy, tt, acc, rej, result, n

    def run_once() -> dict[str, Any]:
        yy, tt = y, t0
        acc = rej = n_closing = 0
        closing = phase == CLOSING
        ps = ps0.copy()
        result = "successful"
        for a, b, thrust in pieces:
            if thrust and model.close_condition(yy[:6 * nn].reshape(nn, 6)[:, :3]):
                closing = True  # the reference's phase machine switches to CLOSING here
                break
            r = net.solve(yy, a, b, thrust, rtol, atol)
            yy, tt = r["y"], r["t"]
            acc += r["n_accepted"]
            rej += r["n_rejected"]
            if r["event"]:
                closing = True
                result = "close trigger"
                break
            if not r["ok"]:
                result = r["result"]
                break
        if closing and ps.phase != CLOSING and result in ("successful", "close trigger"):
            # THRUST -> CLOSING as in reference._phase_step: the segment lengths at t_close
            ps.phase, ps.t_close = CLOSING, tt
            ps.seg_len0 = model.segment_lengths(yy[:6 * nn].reshape(nn, 6)[:, :3])
        if ps.phase == CLOSING and tt < t1:
            yy, tt, acc, rej, res, n_closing = closing_phase(yy, tt, ps, acc, rej)
            if res != "successful":  # a closing failure; else the window's result ("close trigger") stays
                result = res
        return {"y": yy, "t": tt, "n_accepted": acc, "n_rejected": rej, "closing": closing,
                "result": result, "phase_state": ps, "n_closing_pieces": n_closing}

    w0 = time.perf_counter()
    r = run_once()
    first = time.perf_counter() - w0
    run_s = compile_s = math.nan
    if timed:
        w0 = time.perf_counter()
        r2 = run_once()
        run_s = time.perf_counter() - w0
        compile_s = first - run_s
        if not np.array_equal(r2["y"], r["y"]):  # a compiled XLA program is deterministic on the CPU
            raise RuntimeError("the second Bosh3 call gave a different state")
    yy = r["y"]
    ys = yy[:6 * nn].reshape(nn, 6)
    q = yy[6 * nn:6 * nn + 4]
    ps = r["phase_state"]
    model.forces(ys, r["t"], ps if ps.phase == CLOSING else PhaseState(phase=THRUST if r["t"] >= ms.t_on
                                                                       else FREE), q, yy[6 * nn + 4:], None)
    return {
        "x_final": ys[:, :3].copy(),
        "v_final": ys[:, 3:].copy(),
        "q_final": q / np.linalg.norm(q),
        "w_final": yy[6 * nn + 4:].copy(),
        "y_final": yy.copy(),
        "t_end": r["t"],
        "n_accepted": r["n_accepted"],
        "n_rejected": r["n_rejected"],
        "n_pieces": len(pieces) + r["n_closing_pieces"],
        "closing_reached": r["closing"],
        "t_close": ps.t_close,
        "locked": ps.locked.copy(),
        "locked_pairs": int(ps.locked.sum()),
        "result": r["result"],
        "n_contacts_end": int(model.n_contacts),
        "first_call_s": first,
        "run_s": run_s,
        "compile_s": compile_s,
        "rtol": float(rtol),
        "atol": float(atol),
        "integrator": "diffrax Bosh3 + PIDController (JAX, float64)",
    }
