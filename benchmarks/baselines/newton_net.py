"""The warpnet tether net in Newton (``newton`` 1.8, the general-purpose Warp physics engine): a baseline.

What a user would otherwise write with a general engine: the same net (knots, MUs, threads, corner
threads, masses, stiffness, damping and knot radius all taken from :class:`warpnet.model.NetModel`)
as Newton particles and springs, the target as a Newton cylinder shape on a kinematic body, one Newton
world per scenario (``ModelBuilder.replicate``), ``newton.solvers.SolverSemiImplicit`` (symplectic
Euler) at ``dt = 1e-4`` s, a ``newton.CollisionPipeline`` run every step for the particle-cylinder
contacts, MU thrust as external particle forces, and on CUDA the stepping captured in CUDA graphs
(``wp.ScopedCapture`` over ``steps_per_graph`` steps, as Newton's examples do). Optional: the module
imports without ``newton``; :func:`newton_available` tells whether it can run
(``pip install --no-deps newton==1.8.0``, whose only hard requirement is ``warp-lang>=1.17``).

Each step is: ``state.clear_forces()``; one kernel (ours) adding the MU thrust to ``particle_f``;
one kernel (ours) advancing the kinematic target's orientation by its angular velocity (Newton's
semi-implicit solver passes kinematic bodies through unchanged, so a spinning kinematic body needs
this one-thread-per-world kernel; cheap, so the target spins); ``CollisionPipeline.collide``;
``SolverSemiImplicit.step``. Particle self-contact is off (``model.particle_grid = None``), as in
warpnet's default. The target is a jointless kinematic link (``add_link``): no joint work in the
solver. Newton's own costs are kept as a user gets them: the collision pipeline's rigid passes run
(with no rigid pairs), and the particle-shape contact force kernel is launched over
``soft_contact_max`` = every particle-shape pair (one thread per node and world) each step.

Physics differences from warpnet (docs/physics.md), all consequences of Newton's built-in models:

* **Threads push.** Newton springs are bilateral Kelvin-Voigt: ``f = k (d - l) + c d_dot`` also when
  compressed, and damp when slack; warpnet's threads are tension-only (zero force, no damping, at
  ``d <= l``). Newton has no tension-only spring in its semi-implicit solver. From MODEL.md's packed
  initial state (knots at 5 % of the mesh) every thread starts compressed by 95 % of its length and
  pushes with ~5e4 N on gram-scale knots: the Newton net blows itself open at hundreds of m/s.
  ``initial="packed"`` reproduces that (momentum is still conserved, which is what the sanity check
  tests); ``initial="flat"`` (the benchmark default) starts the net deployed flat at its natural
  lengths, at rest, with the MUs ejected from their corner-thread positions, so the worlds stay
  finite and contact-free during the timed free flight.
* **Contact.** Newton's soft particle-shape contact: its ``create_soft_contacts`` evaluates the
  cylinder SDF once per ``collide`` (every step here) and freezes the contact point and normal for
  the force kernel; normal ``f = k_c pen - kd min(v_n, 0)``, one ``kd`` for every particle (warpnet:
  ``c_i = 2 zeta sqrt(k_c m_i)`` per node; we use the knot value, so the 2 kg MUs are under-damped);
  friction ``min(kf |v_t|, mu k_c pen)`` with a constant viscous slope ``kf`` (we use warpnet's
  stability cap ``m_knot / dt``; warpnet: ``mu F_n / max(v_f, mu F_n dt / m)``) and one ``mu`` for
  knots and MUs (``mu_knot``; warpnet gives the MUs ``mu_mu = 0.336``). Newton averages the particle
  and shape material constants, so both are set to the same values. The cylinder is Newton's
  (capped, flat ends, same radius 1.95 m and half-length 5.5 m as warpnet's SDF).
* **Target motion.** A kinematic body with a constant inertial angular velocity ``W = R0 w0``
  (warpnet integrates torque-free Euler equations, under which ``w`` precesses about the axis); CoM
  fixed at P as in warpnet.
* **Absent:** the main tether (slack at 80 m for the default scenarios, so no force anyway), the
  phase machine (t_on, t_open, t_close triggers; thrust here is applied from t = 0 whenever
  ``thrust=True``), the closing line and locks, divergence flags (Newton instead clamps particle
  speed at ``particle_max_velocity`` = 1e5 m/s), the CQI scoring, and warpnet's compensated
  position summation. This baseline times stepping only.

Entry points: :func:`build` (a :class:`NewtonNet` of ``n_worlds`` worlds), :func:`run_newton`
(knot-steps/s), :func:`sanity_check` (centre-of-mass closed forms on the CPU). Run
``python -m benchmarks.baselines.newton_net`` for the sanity check and a small CPU timing.
"""

from __future__ import annotations

import importlib.util
import math
import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["newton_available", "NewtonNet", "NewtonRun", "build", "run_newton", "sanity_check",
           "scenarios", "SEED"]

SEED = 2025
"""Seed of :func:`scenarios` (the same as benchmarks/cases.py's random target states)."""


def newton_available() -> bool:
    """Whether the optional ``newton`` package can be imported."""
    try:
        return importlib.util.find_spec("newton") is not None
    except (ImportError, ValueError):
        return False


def scenarios(n: int, seed: int = SEED) -> np.ndarray:
    """``(n, 18)`` scenarios: random target states (unit-cube draws, as benchmarks/cases.py's
    ``_targets``) with every control at the mean of its bound (Fixed-Control)."""
    import warpnet

    sp = warpnet.SPACE
    t = sp.from_unit(np.random.default_rng(seed).random((n, 18)))[:, :9]
    return np.hstack([t, np.tile(sp.mean[9:], (n, 1))])


_kernels = None


def _get_kernels():
    """The two small kernels of ours, defined on first use (so that importing needs no Warp init)."""
    global _kernels
    if _kernels is None:
        import warp as wp

        @wp.kernel
        def add_thrust(mu_index: wp.array(dtype=wp.int32), force: wp.array(dtype=wp.vec3),
                       particle_f: wp.array(dtype=wp.vec3)):
            tid = wp.tid()
            p = mu_index[tid]
            particle_f[p] = particle_f[p] + force[tid]

        @wp.kernel
        def spin_bodies(body_q: wp.array(dtype=wp.transform), body_qd: wp.array(dtype=wp.spatial_vector),
                        dt: float):
            # kinematic body: rotate by its (inertial) angular velocity; the CoM stays put
            tid = wp.tid()
            X = body_q[tid]
            w = wp.spatial_bottom(body_qd[tid])
            a = wp.length(w)
            if a > 0.0:
                dq = wp.quat_from_axis_angle(w / a, a * dt)
                body_q[tid] = wp.transform(wp.transform_get_translation(X),
                                           wp.normalize(dq * wp.transform_get_rotation(X)))

        _kernels = (add_thrust, spin_bodies)
    return _kernels


@dataclass
class NewtonNet:
    """``n_worlds`` copies of the net and target in one Newton model, ready to step.

    ``advance(n)`` steps every world ``n`` times (CUDA: replays of a captured graph of
    ``steps_per_graph`` steps plus single steps); ``state()`` returns positions and velocities as
    ``(n_worlds, n_nodes, 3)`` NumPy arrays in warpnet's node order (knots r*N + c, then MU1..MU4).
    """

    cfg: object
    net: object  # warpnet NetModel
    model: object
    solver: object
    pipeline: object
    contacts: object
    control: object
    state_0: object
    state_1: object
    mu_index: object
    thrust: object
    n_worlds: int
    device: str
    dt: float
    steps_per_graph: int = 100
    spin: bool = True
    steps: int = 0
    build_s: float = 0.0
    _graph: object = None
    _kinds: tuple = field(default_factory=tuple)

    @property
    def n_nodes(self) -> int:
        return self.net.n_nodes

    @property
    def n_knots(self) -> int:
        return self.net.n_knots

    def _step(self):
        import warp as wp

        add_thrust, spin_bodies = _get_kernels()
        s0, s1 = self.state_0, self.state_1
        s0.clear_forces()
        wp.launch(add_thrust, dim=self.mu_index.shape[0], inputs=[self.mu_index, self.thrust],
                  outputs=[s0.particle_f], device=self.device)
        if self.spin:
            wp.launch(spin_bodies, dim=self.model.body_count, inputs=[s0.body_q, s0.body_qd, self.dt],
                      device=self.device)
        self.pipeline.collide(s0, self.contacts)
        self.solver.step(s0, s1, self.control, self.contacts, self.dt)
        self.state_0, self.state_1 = s1, s0

    def capture(self) -> float:
        """Capture the CUDA graph of ``steps_per_graph`` steps (no-op on the CPU); returns seconds."""
        import warp as wp

        if not self.device.startswith("cuda") or self._graph is not None:
            return 0.0
        t0 = time.perf_counter()
        with wp.ScopedCapture(device=self.device) as cap:
            for _ in range(self.steps_per_graph):  # even: the states end where they started
                self._step()
        self._graph = cap.graph
        wp.synchronize_device(self.device)
        return time.perf_counter() - t0

    def advance(self, n_steps: int) -> None:
        import warp as wp

        n_steps = int(n_steps)
        if self.device.startswith("cuda"):
            self.capture()
            for _ in range(n_steps // self.steps_per_graph):
                wp.capture_launch(self._graph)
            rest = n_steps % self.steps_per_graph
        else:
            rest = n_steps
        for _ in range(rest):
            self._step()
        self.steps += n_steps

    def synchronize(self) -> None:
        import warp as wp

        wp.synchronize_device(self.device)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        shape = (self.n_worlds, self.n_nodes, 3)
        return (self.state_0.particle_q.numpy().reshape(shape).copy(),
                self.state_0.particle_qd.numpy().reshape(shape).copy())

    def masses(self) -> np.ndarray:
        return self.model.particle_mass.numpy().reshape(self.n_worlds, self.n_nodes).copy()

    def springs(self) -> dict[str, np.ndarray]:
        """Per-world spring tables (node indices local to the world)."""
        n = self.model.spring_count // self.n_worlds
        idx = self.model.spring_indices.numpy().reshape(self.n_worlds, n, 2)
        idx = idx - (np.arange(self.n_worlds) * self.n_nodes)[:, None, None]
        return {"i": idx[..., 0], "j": idx[..., 1],
                "rest": self.model.spring_rest_length.numpy().reshape(self.n_worlds, n),
                "k": self.model.spring_stiffness.numpy().reshape(self.n_worlds, n),
                "c": self.model.spring_damping.numpy().reshape(self.n_worlds, n)}

    def com(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre of mass of every world (knots and MUs): position and velocity, ``(n_worlds, 3)``."""
        x, v = self.state()
        m = self.masses()[..., None]
        return (m * x).sum(1) / m.sum(1), (m * v).sum(1) / m.sum(1)


def _initial_state(net, initial: str) -> tuple[np.ndarray, np.ndarray]:
    if initial == "packed":
        return net.x0.copy(), net.v0.copy()
    if initial != "flat":
        raise ValueError(f"initial must be 'packed' or 'flat'; got {initial!r}")
    from warpnet.model import MU_SIGNS

    n, l0 = net.n_side, net.mesh
    rr, cc = np.divmod(np.arange(net.n_knots), n)
    x = np.zeros((net.n_nodes, 3))
    x[: net.n_knots, 0] = cc * l0
    x[: net.n_knots, 1] = rr * l0
    x[net.n_knots:, :2] = x[net.corner_knots, :2] + l0 * MU_SIGNS  # corner threads at sqrt(2) l0
    return x, net.v0.copy()  # knots at rest, MUs with their ejection velocities


def build(n_worlds: int = 1, device: str = "cpu", *, cfg=None, scen: np.ndarray | None = None,
          initial: str = "flat", thrust: bool = True, spin: bool = True, steps_per_graph: int = 100,
          soft_contact_gap: float = 0.01) -> NewtonNet:
    """Build ``n_worlds`` worlds of the net of ``cfg`` (default ``warpnet.reference()``) in Newton.

    ``scen``: ``(n_worlds, 18)`` scenarios in the table's units (default :func:`scenarios`): target
    pose and rates, thrust controls. ``initial``: 'flat' (deployed at natural lengths) or 'packed'
    (MODEL.md's state, see the module docstring). ``thrust``: MU thrust from t = 0 (else zero force;
    the kernel still runs). ``spin``: the target rotates (else it is static).
    """
    import newton
    import warp as wp
    from scipy.spatial.transform import Rotation

    import warpnet
    from warpnet.controllers import thrust_vectors
    from warpnet.model import NetModel

    if steps_per_graph < 2 or steps_per_graph % 2:
        raise ValueError("steps_per_graph must be an even integer >= 2")
    t_start = time.perf_counter()
    cfg = cfg or warpnet.reference()
    net = NetModel(cfg)
    dt = float(cfg.integrator.dt)
    scen = scenarios(n_worlds) if scen is None else warpnet.SPACE.validate(scen, what="scenarios")
    if len(scen) != n_worlds:
        raise ValueError(f"scen has {len(scen)} rows for {n_worlds} worlds")
    si = warpnet.SPACE.to_si(scen)

    # --- one world: particles, springs, target ---------------------------------------------------
    ct, tg = cfg.contact, cfg.target
    w = newton.ModelBuilder(gravity=(0.0, 0.0, 0.0))
    x0, v0 = _initial_state(net, initial)
    w.add_particles([tuple(p) for p in x0], [tuple(v) for v in v0], [float(m) for m in net.mass],
                    radius=[float(r) for r in net.radius])
    L = net.links
    for i, j, k, c in zip(L.i, L.j, L.k, L.c, strict=True):
        w.add_spring(int(i), int(j), float(k), float(c), 0.0)
    # add_spring takes the rest length from the initial positions; set warpnet's natural lengths
    w.spring_rest_length[-len(L.rest):] = [float(r) for r in L.rest]
    kd = 2.0 * ct.damping_ratio * math.sqrt(ct.stiffness * float(np.median(net.knot_mass)))
    kf = float(net.knot_mass.min()) / dt
    shape_cfg = newton.ModelBuilder.ShapeConfig(ke=ct.stiffness, kd=kd, kf=kf, mu=ct.mu_knot,
                                                density=tg.mass / tg.volume)
    body = w.add_link(mass=tg.mass, is_kinematic=True, label="target")  # no joint: nothing to solve
    w.add_shape_cylinder(body, radius=tg.radius, half_height=0.5 * tg.length, cfg=shape_cfg)

    # --- one Newton world per scenario ------------------------------------------------------------
    top = newton.ModelBuilder(gravity=(0.0, 0.0, 0.0))
    top.replicate(w, n_worlds)
    model = top.finalize(device=device)
    model.soft_contact_ke = ct.stiffness  # Newton averages these with the shape's material
    model.soft_contact_kd = kd
    model.soft_contact_kf = kf
    model.soft_contact_mu = ct.mu_knot
    model.particle_grid = None  # no particle self-contact (warpnet default), before the solver

    state_0, state_1 = model.state(), model.state()
    # per-world target pose and spin: R0 = Rz Ry Rx (3-2-1), inertial W = R0 w0 (kept constant)
    rot = Rotation.from_euler("ZYX", si[:, [5, 4, 3]])
    pose = np.hstack([si[:, 0:3], rot.as_quat()]).astype(np.float32)  # (p, q xyzw)
    W = rot.apply(si[:, 6:9]) if spin else np.zeros((n_worlds, 3))
    twist = np.hstack([np.zeros((n_worlds, 3)), W]).astype(np.float32)  # (v, w), CoM at rest
    for s in (state_0, state_1):
        s.body_q.assign(wp.array(pose, dtype=wp.transform, device=device))
        s.body_qd.assign(wp.array(twist, dtype=wp.spatial_vector, device=device))
    # MU thrust: 4 particles per world
    mus = (np.arange(n_worlds)[:, None] * net.n_nodes + net.n_knots + np.arange(4)[None, :]).ravel()
    force = thrust_vectors(si[:, 9:18]) if thrust else np.zeros((n_worlds, 4, 3))
    mu_index = wp.array(mus.astype(np.int32), dtype=wp.int32, device=device)
    thrust_f = wp.array(force.reshape(-1, 3).astype(np.float32), dtype=wp.vec3, device=device)

    pipeline = newton.CollisionPipeline(model, broad_phase="explicit", soft_contact_gap=soft_contact_gap)
    contacts = pipeline.contacts()
    solver = newton.solvers.SolverSemiImplicit(model, angular_damping=0.0)
    out = NewtonNet(cfg=cfg, net=net, model=model, solver=solver, pipeline=pipeline, contacts=contacts,
                    control=model.control(), state_0=state_0, state_1=state_1, mu_index=mu_index,
                    thrust=thrust_f, n_worlds=n_worlds, device=str(model.device), dt=dt,
                    steps_per_graph=steps_per_graph, spin=spin)
    out.build_s = time.perf_counter() - t_start
    return out


@dataclass
class NewtonRun:
    """Timing of :func:`run_newton`: ``knot_steps_per_s`` (median over repeats, stepping only,
    synchronised) with every repeat's rate, and the one-off costs reported apart."""

    knot_steps_per_s: float
    rates: list
    n_worlds: int
    n_steps: int
    device: str
    build_s: float
    compile_s: float
    capture_s: float
    finite: bool

    def __float__(self) -> float:
        return self.knot_steps_per_s


def run_newton(n_worlds: int, n_steps: int, device: str = "cpu", *, repeats: int = 3,
               warmup_steps: int | None = None, **build_kw) -> NewtonRun:
    """Knot-steps/s of the Newton net: ``n_worlds`` worlds, ``n_steps`` steps per timed repeat.

    One untimed warm-up (``warmup_steps``, default: one graph's worth on CUDA, 2 steps on the CPU)
    loads and compiles the kernels (``compile_s``; includes the first graph capture on CUDA, also
    given alone as ``capture_s``). Each repeat is then timed from a synchronised start to a
    synchronised end. knot-steps = n_worlds * n_steps * n_knots (as warpnet's benchmarks count).
    """
    import warp as wp

    wp.config.quiet = True
    wp.init()
    net = build(n_worlds, device, **build_kw)
    cuda = net.device.startswith("cuda")
    t0 = time.perf_counter()
    capture_s = 0.0
    if cuda:
        net._step()  # eager: loads every module before the capture
        net._step()
        net.synchronize()
        capture_s = net.capture()
        net.advance(net.steps_per_graph if warmup_steps is None else warmup_steps)
    else:
        net.advance(2 if warmup_steps is None else warmup_steps)
    net.synchronize()
    compile_s = time.perf_counter() - t0
    rates = []
    for _ in range(repeats):
        net.synchronize()
        t = time.perf_counter()
        net.advance(n_steps)
        net.synchronize()
        rates.append(n_worlds * n_steps * net.n_knots / (time.perf_counter() - t))
    x, v = net.state()
    return NewtonRun(float(np.median(rates)), [float(r) for r in rates], n_worlds, n_steps, net.device,
                     net.build_s, compile_s, capture_s, bool(np.isfinite(x).all() and np.isfinite(v).all()))


def closed_form_com(net, n_steps: int, force_total: np.ndarray | None = None, x0=None, v0=None):
    """Centre of mass after ``n_steps`` semi-implicit Euler steps under a constant total external
    force (``(n_worlds, 3)`` or None): ``v_n = V + n dt a``, ``x_n = X + n dt V + n(n+1)/2 dt^2 a``
    (internal spring forces cancel in pairs)."""
    m = net.mass
    x0 = net.x0 if x0 is None else x0
    v0 = net.v0 if v0 is None else v0
    M = m.sum()
    X = (m[:, None] * x0).sum(0) / M
    V = (m[:, None] * v0).sum(0) / M
    a = np.zeros(3) if force_total is None else np.asarray(force_total) / M
    dt = net.cfg.integrator.dt
    n = n_steps
    return X + n * dt * V + 0.5 * n * (n + 1) * dt * dt * a, V + n * dt * a


def sanity_check(cfg=None, *, n_worlds: int = 2, n_steps: int = 300, compare_warpnet: bool = True) -> dict:
    """Centre-of-mass checks on the CPU (errors in m and m/s; ``ok`` with the stated tolerances).

    1. Free flight from MODEL.md's packed state with ejected MUs, no thrust, target far away: the COM
       moves at the constant ejection-momentum velocity (``com_free_*``); with ``compare_warpnet``
       warpnet's simulator is stepped from the same state and its COM compared (``warpnet_*``;
       before t_on, with its tether slack, it obeys the same closed form).
    2. Flat net with thrust on all four MUs: the COM follows the discrete constant-acceleration
       closed form under the summed thrust (``com_thrust_*``).
    Tolerances: 2e-4 m in position, 2e-4 m/s in velocity (float32 sums of ~500 terms over a few
    hundred steps; the blown-open packed Newton net has knots at hundreds of m/s).
    """
    import warp as wp

    import warpnet
    from warpnet.controllers import thrust_vectors

    wp.config.quiet = True
    cfg = cfg or warpnet.reference()
    scen = scenarios(n_worlds)
    scen[:, 2] = -60.0  # target CoM 60 m below: no contact within the window
    out: dict = {"n_worlds": n_worlds, "n_steps": n_steps, "tol_x": 2e-4, "tol_v": 2e-4}

    nt = build(n_worlds, "cpu", cfg=cfg, scen=scen, initial="packed", thrust=False)
    nt.advance(n_steps)
    x_c, v_c = nt.com()
    X, V = closed_form_com(nt.net, n_steps)
    out["com_free_x_err"] = float(np.abs(x_c - X).max())
    out["com_free_v_err"] = float(np.abs(v_c - V).max())
    out["newton_max_speed"] = float(np.linalg.norm(nt.state()[1], axis=-1).max())
    out["spring_count"] = int(nt.model.spring_count // n_worlds)
    ok = out["com_free_x_err"] < out["tol_x"] and out["com_free_v_err"] < out["tol_v"]

    if compare_warpnet:
        sim = warpnet.Simulator(cfg, device="cpu")
        b = sim.batch(scen)
        b.advance(n_steps)
        xw, vw = b.state()
        m = sim.model.mass[None, :, None]
        xw_c, vw_c = (m * xw).sum(1) / m.sum(), (m * vw).sum(1) / m.sum()
        out["warpnet_x_err"] = float(np.abs(xw_c - X).max())
        out["warpnet_v_err"] = float(np.abs(vw_c - V).max())
        out["newton_vs_warpnet_x"] = float(np.abs(x_c - xw_c).max())
        ok = ok and out["warpnet_x_err"] < out["tol_x"] and out["newton_vs_warpnet_x"] < 2 * out["tol_x"]

    nf = build(n_worlds, "cpu", cfg=cfg, scen=scen, initial="flat", thrust=True)
    x0f, v0f = _initial_state(nf.net, "flat")
    nf.advance(n_steps)
    x_c, v_c = nf.com()
    ftot = thrust_vectors(warpnet.SPACE.to_si(scen)[:, 9:18]).sum(1)
    X, V = closed_form_com(nf.net, n_steps, ftot, x0f, v0f)
    out["com_thrust_x_err"] = float(np.abs(x_c - X).max())
    out["com_thrust_v_err"] = float(np.abs(v_c - V).max())
    ok = ok and out["com_thrust_x_err"] < out["tol_x"] and out["com_thrust_v_err"] < out["tol_v"]
    out["ok"] = bool(ok)
    return out


def _main() -> int:
    import argparse
    import json

    p = argparse.ArgumentParser(description="Newton baseline: sanity check and a small timing")
    p.add_argument("--device", default="cpu")
    p.add_argument("--worlds", type=int, default=4)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--no-check", action="store_true")
    a = p.parse_args()
    if not newton_available():
        print("newton is not installed (pip install --no-deps newton==1.8.0)")
        return 1
    if not a.no_check:
        print(json.dumps(sanity_check(), indent=1))
    r = run_newton(a.worlds, a.steps, a.device)
    print(json.dumps(r.__dict__, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
