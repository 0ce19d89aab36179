"""The batched simulator and rollout API.

>>> sim = Simulator(reference(), device="cpu")
>>> res = sim.run(scenarios)                              # (n, 18) in the table's units
>>> res = sim.run(targets, controller=FixedControl())     # (n, 9) target states

Every world runs to its own t_end; finished worlds are frozen. On CUDA the stepping loop replays a
captured graph of ``steps_per_launch`` steps; on the CPU independent lanes of worlds are stepped
from one thread per core, each lane one fat launch per ``steps_per_launch`` steps. Batches larger
than ``max_batch`` run as consecutive chunks.
"""

from __future__ import annotations

import math
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp
from scipy.spatial.transform import Rotation

from kernels import fused as _fused
from kernels import integrate as _integrate
from kernels import prefix as _kprefix
from kernels import types as _types

from . import hullpool as _hullpool
from . import prefix as _prefix
from .config import SimConfig, reference
from .controllers import CONTROL_SPACE, Controller, thrust_vectors
from .model import NetModel
from .params import SPACE, TARGET_NAMES, ParameterSpace
from .qoi import CQI_SUCCESS, LOCKS_SUCCESS, cqi, hulls
from .results import Results

__all__ = ["Simulator", "Batch", "default_device", "TARGET_SPACE"]

TARGET_SPACE = ParameterSpace(TARGET_NAMES)

wp.config.log_level = wp.LOG_WARNING  # no init banner or per-module load lines
_init_lock = threading.Lock()


def default_device() -> str:
    """'cuda:0' when a CUDA device is present, else 'cpu'."""
    with _init_lock:
        wp.init()
    return "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"


def _vec3(a, device):
    return wp.array(np.ascontiguousarray(a, dtype=np.float32), dtype=wp.vec3, device=device)


class Simulator:
    """Batched tether-net capture simulator.

    Args:
        config: the simulation config (default :func:`warpnet.config.reference`).
        device: 'cpu', 'cuda', 'cuda:N' or None (CUDA when present).
        progress: show a progress bar for each run by default.
        model: a prebuilt (possibly custom, see :meth:`NetModel.from_links`) model of ``config``.
    """

    def __init__(self, config: SimConfig | None = None, device: str | None = None, *, progress: bool = False,
                 model: NetModel | None = None):
        self.cfg = config or reference()
        self.model = model if model is not None else NetModel(self.cfg)
        with _init_lock:
            wp.init()
        self.device = str(wp.get_device(device or default_device()))
        self.progress = progress
        self._model_data: dict = {}
        self._prefixes: dict = {}  # (rec_every, snapshot steps) -> SharedPrefix | None
        self._trunks: dict = {}  # the last (rec_every, snapshot steps, controls) -> Trunk | None

    # ------------------------------------------------------------------ public API
    def run(
        self,
        inputs,
        controller: Controller | None = None,
        observations=None,
        *,
        record_mu: bool = False,
        record_rate: float = 10.0,
        snapshot_times=(),
        keep_final: bool = False,
        progress: bool | None = None,
    ) -> Results:
        """Simulate n scenarios to their t_end and score them.

        Args:
            inputs: ``(n, 18)`` scenarios in the table's units (see :mod:`warpnet.params`), or their record
                form (mapping / structured array). With a ``controller``: ``(n, 9)`` target states (or
                ``(n, 18)``, whose control columns are then replaced).
            controller: maps ``observations (n, 9) -> controls (n, 9)``; None uses the inputs' controls.
            observations: what the controller sees (default: the true target states), e.g. noisy ones.
            record_mu: record MU positions at ``record_rate`` Hz.
            snapshot_times: times (s) at which to record all node positions.
            keep_final: return the node positions at t_end.
            progress: show a progress bar (default: the simulator's setting).
        """
        scen = self.scenarios(inputs, controller, observations)
        cfg = self.cfg
        dt = cfg.integrator.dt
        rec_every, snap_steps = self._recording(record_mu, record_rate, snapshot_times)
        show = self.progress if progress is None else progress
        t0 = time.perf_counter()
        parts = []
        mb = cfg.integrator.max_batch
        for lo in range(0, len(scen), mb):
            parts.append(self._run_chunk(scen[lo:lo + mb], rec_every, snap_steps, keep_final, show))
        res = Results.concatenate(parts)
        res.meta["step_s"] = sum(p.meta["step_s"] for p in parts)
        res.meta["score_s"] = sum(p.meta["score_s"] for p in parts)
        for k in ("prefix_s", "prefix_worlds", "trunk_worlds", "checkpoint_worlds", "trunk_steps",
                  "shared_steps", "shared_world_steps"):
            res.meta[k] = sum(p.meta[k] for p in parts)
        res.meta["prefix_steps"] = max(p.meta["prefix_steps"] for p in parts)
        wall = time.perf_counter() - t0
        res.meta.update({"device": self.device, "preset": cfg.name, "dt": dt, "wall_s": wall,
                         "scenarios_per_s": len(scen) / wall if wall > 0 else float("inf")})
        if rec_every:
            res.mu_times = np.arange(res.mu_positions.shape[1]) * rec_every * dt
        if snap_steps.size:
            res.snapshot_times = snap_steps * dt
        return res

    def shared_prefix(self, record_mu: bool = False, record_rate: float = 10.0,
                      snapshot_times=()) -> _prefix.SharedPrefix | None:
        """The free flight before thrust-on that runs with these recordings share
        (``integrator.shared_prefix``, :mod:`warpnet.prefix`), computed on first use and kept; None
        where there is none (option off, thrust from t = 0, or the prefix world diverged)."""
        return self._shared_prefix(*self._recording(record_mu, record_rate, snapshot_times))[0]

    def shared_trunk(self, controls, record_mu: bool = False, record_rate: float = 10.0,
                     snapshot_times=()) -> _prefix.Trunk | None:
        """The shared trajectory past thrust-on of worlds with ``controls`` ((9,) psi_1..F_T in the
        table's units), as runs of worlds that all have these controls use it (:mod:`warpnet.prefix`;
        a run whose worlds share several sets of controls steps one trunk per set, together);
        computed on first use and kept; None where there is none."""
        controls = CONTROL_SPACE.validate(np.atleast_2d(controls), what="controls")[0]
        rec_every, snap_steps = self._recording(record_mu, record_rate, snapshot_times)
        prefix = self._shared_prefix(rec_every, snap_steps)[0]
        if prefix is None or not self.cfg.integrator.shared_trunk:
            return None
        return self._trunk(prefix, rec_every, snap_steps, controls)[0]

    def _shared_prefix(self, rec_every: int, snap_steps: np.ndarray):
        """(the prefix or None, seconds this call spent computing it: 0 when kept from before)."""
        if not self.cfg.integrator.shared_prefix:
            return None, 0.0
        return _kept(self._prefixes, (rec_every, tuple(snap_steps.tolist())),
                     lambda: _prefix.compute(self, rec_every, snap_steps))

    def _trunk(self, prefix, rec_every: int, snap_steps: np.ndarray, controls: np.ndarray):
        """(the trunks of ``controls`` ((G, 9): one group each) or None, seconds this call spent
        computing them)."""
        controls = np.atleast_2d(np.asarray(controls, float))
        key = (rec_every, tuple(snap_steps.tolist()), tuple(map(tuple, controls.tolist())))
        if key not in self._trunks:  # only the last one is kept (many groups' trunks hold gigabytes)
            self._trunks.clear()
        return _kept(self._trunks, key,
                     lambda: _prefix.compute_trunk(self, prefix, rec_every, snap_steps, controls))

    def forget_prefix(self) -> None:
        """Drop the kept shared prefixes and trunks (the next run computes its own: benchmarks time it)."""
        self._prefixes.clear()
        self._trunks.clear()

    def scenarios(self, inputs, controller: Controller | None = None, observations=None) -> np.ndarray:
        """The validated ``(n, 18)`` scenario matrix a run would simulate (controls filled in)."""
        if isinstance(inputs, np.ndarray) and inputs.dtype.names is not None or isinstance(inputs, dict):
            space = SPACE if controller is None else TARGET_SPACE
            inputs = space.from_records(inputs)
        x = np.asarray(inputs, dtype=float)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or len(x) == 0:
            raise ValueError(f"inputs must be a non-empty (n, 18) or (n, 9) matrix; got shape {x.shape}")
        if controller is None:
            if observations is not None:
                raise ValueError("observations are only used with a controller")
            return SPACE.validate(x, what="scenarios")
        if x.shape[1] not in (9, 18):
            raise ValueError(f"with a controller, inputs must be (n, 9) target states or (n, 18) scenarios; "
                             f"got shape {x.shape}")
        targets = TARGET_SPACE.validate(x[:, :9], what="target states")
        obs = targets if observations is None else np.asarray(observations, dtype=float)
        if obs.shape != targets.shape:
            raise ValueError(f"observations must have shape {targets.shape}; got {obs.shape}")
        if not np.all(np.isfinite(obs)):
            raise ValueError("observations contain non-finite values")
        controls = np.asarray(controller(obs), dtype=float)
        if controls.shape != (len(targets), 9):
            raise ValueError(f"controller returned shape {controls.shape}; expected ({len(targets)}, 9)")
        controls = CONTROL_SPACE.validate(controls, what=f"controls returned by {controller!r}")
        return np.concatenate([targets, controls], axis=1)

    def warmup(self) -> float:
        """Compile (or load from Warp's cache) the kernels for this device and, on a GPU host with cores
        to spare, start the hull workers (``hull_pool``); returns seconds."""
        t0 = time.perf_counter()
        self.hull_pool()
        wp.load_module(_integrate, device=self.device)
        if self.cfg.integrator.shared_prefix:
            wp.load_module(_kprefix, device=self.device, block_dim=_types.world_block(self.device))
        if self.kernel == "fused":
            # Warp builds a module per block size: load the ones the launches use (launch_fused)
            npt = self._nodes_per_thread()
            every = [0] + ([_prefix.SAMPLE_EVERY] if self.cfg.integrator.shared_prefix else [])
            block = _fused.block_dim(self.model.n_nodes, npt)
            for se in every:  # the batch's kernel, and the shared world's variant that samples its states
                k = _fused.fused_kernel(self.model.n_nodes, npt, self.cfg.integrator.fast_math, se)
                wp.load_module(k.module, device=self.device, block_dim=block)
            wp.load_module(_fused, device=self.device, block_dim=_types.world_block(self.device))
        return time.perf_counter() - t0

    def hull_pool(self) -> _hullpool.HullPool | None:
        """The worker processes that compute the hulls of finished worlds while a GPU steps the others
        (``warpnet.hullpool.shared``: one set per process, started on first use); None on the CPU or
        where the host has fewer than ``hullpool.MIN_CORES`` cores (one host thread computes them)."""
        return _hullpool.shared() if self.device != "cpu" else None

    @property
    def kernel(self) -> str:
        """The stepping kernels this simulator runs: ``integrator.kernel``, with 'auto' = 'fused' on
        CUDA (faster there, bit-identical results: benchmarks/NOTES.md) and 'reference' on the CPU."""
        kind = self.cfg.integrator.kernel
        if kind == "auto":
            kind = "reference" if self.device == "cpu" or self._nodes_per_thread() == 0 else "fused"
        return kind

    # ------------------------------------------------------------------ internals
    def _nodes_per_thread(self) -> int:
        """Nodes per thread of the fused kernel (see IntegratorConfig): the configured number, else the
        fewest from NODES_PER_THREAD up whose block fits (at most 1,024 threads); 0 where none does (a
        very large net, or one whose links admit no lane assignment, model._lanes: 'auto' then runs
        the reference kernels)."""
        nm = self.model
        if not nm.lanes_ok:
            return 0
        if self.cfg.integrator.nodes_per_thread:
            return self.cfg.integrator.nodes_per_thread
        for npt in range(_fused.NODES_PER_THREAD, 5):
            if _fused.block_dim(nm.n_nodes, npt) <= 1024:
                return npt
        return 0

    def _device_model(self, rec_every: int, snap_steps: np.ndarray, contact: bool = True,
                      max_speed: float | None = None):
        """The model's device data; the prefix world's: ``contact=False`` and its own ``max_speed``."""
        key = (rec_every, tuple(snap_steps.tolist()), contact, max_speed)
        if key in self._model_data:
            return self._model_data[key]
        cfg, nm, dev = self.cfg, self.model, self.device
        m = _types.ModelData()
        m.nbr = wp.array(nm.nbr, dtype=wp.int32, device=dev)
        m.nbr_rest = wp.array(nm.nbr_rest, dtype=float, device=dev)
        m.nbr_k = wp.array(nm.nbr_k, dtype=float, device=dev)
        m.nbr_c = wp.array(nm.nbr_c, dtype=float, device=dev)
        m.own_other = wp.array(nm.own_other, dtype=wp.int32, device=dev)
        m.own_rest = wp.array(nm.own_rest, dtype=float, device=dev)
        m.own_k = wp.array(nm.own_k, dtype=float, device=dev)
        m.own_c = wp.array(nm.own_c, dtype=float, device=dev)
        m.in_src = wp.array(nm.in_src, dtype=wp.int32, device=dev)
        m.inv_mass = wp.array(1.0 / nm.mass, dtype=float, device=dev)
        m.mass = wp.array(nm.mass, dtype=float, device=dev)
        m.radius = wp.array(nm.radius, dtype=float, device=dev)
        m.friction = wp.array(nm.friction, dtype=float, device=dev)
        m.contact_c = wp.array(nm.contact_c, dtype=float, device=dev)
        m.anchor_slot = wp.array(nm.anchor_slot, dtype=wp.int32, device=dev)
        m.anchor = wp.array(nm.anchors, dtype=wp.int32, device=dev)
        m.seg_c = wp.array(nm.seg_c, dtype=float, device=dev)
        m.lock_c = wp.array(nm.lock_c, dtype=float, device=dev)
        m.n_knots = nm.n_knots
        m.n_nodes = nm.n_nodes
        m.tether_node = nm.centre_knot if cfg.tether.enabled else -1
        m.tether_anchor = wp.vec3(*nm.tether_anchor.astype(np.float32))
        m.tether_rest = cfg.tether.rest_length
        m.tether_k = nm.tether_k
        m.tether_c = nm.tether_c
        ct, tg = cfg.contact, cfg.target
        m.contact_on = int(ct.enabled and contact)
        m.k_contact = ct.stiffness
        m.friction_v = ct.friction_velocity
        m.cyl_radius = tg.radius
        m.cyl_half = 0.5 * tg.length
        m.bound_radius = math.hypot(tg.radius, 0.5 * tg.length) + float(nm.radius.max()) + 0.01
        cl = cfg.closing
        m.closing_law = 0 if cl.law == "winch" else 1
        m.k_seg = cl.stiffness
        m.max_tension = 3.0e38 if cl.max_tension is None else cl.max_tension
        m.reel_speed = cl.reel_speed
        m.pull_force = cl.pull_force
        m.lock_dist = cl.lock_distance
        m.k_lock = cl.lock_stiffness
        ms, dt = cfg.mission, cfg.integrator.dt
        m.dt = dt
        m.dt64 = wp.float64(dt)
        m.on_step = nm.steps(ms.t_on)
        m.timeout_steps = nm.steps(ms.close_timeout)
        m.capture_steps = nm.steps(ms.capture_duration)
        m.open_offset = ms.open_offset
        m.close_offset = ms.close_offset
        m.close_all = int(ms.close_trigger == "all")
        i1, i2, i3 = tg.inertia
        m.euler_coef = wp.vec3d((i2 - i3) / i1, (i3 - i1) / i2, (i1 - i2) / i3)  # target.euler_coefficients
        m.max_speed = cfg.integrator.max_speed if max_speed is None else max_speed
        m.rec_every = rec_every
        m.snap_step = wp.array(snap_steps if snap_steps.size else np.array([-1], np.int32), dtype=wp.int32,
                               device=dev)
        self._model_data[key] = m
        return m

    def _max_steps(self) -> int:
        return self.model.steps(self.cfg.mission.t_max) + 4

    def _world_data(self, scen: np.ndarray, rec_every: int, n_snap: int):
        """Device per-world data for a lane of scenarios (physical units)."""
        dev, nm = self.device, self.model
        n = len(scen)
        si = SPACE.to_si(scen)
        wd = _types.WorldData()
        wd.target_pos = _vec3(si[:, 0:3], dev)
        wd.thrust = wp.array(thrust_vectors(si[:, 9:18]).astype(np.float32), dtype=wp.vec3, device=dev)
        wd.step = wp.zeros(n, dtype=wp.int32, device=dev)
        wd.phase = wp.zeros(n, dtype=wp.int32, device=dev)
        wd.status = wp.zeros(n, dtype=wp.int32, device=dev)
        wd.open_step = wp.full(n, -1, dtype=wp.int32, device=dev)
        wd.close_step = wp.full(n, -1, dtype=wp.int32, device=dev)
        wd.end_step = wp.full(n, -1, dtype=wp.int32, device=dev)
        wd.bad = wp.zeros(n, dtype=wp.int32, device=dev)
        # 3-2-1 Euler angles: R = Rz(O_Dz0) Ry(O_Dy0) Rx(O_Dx0), body to inertial; scalar-last quaternion
        quat = Rotation.from_euler("ZYX", si[:, [5, 4, 3]]).as_quat()
        wd.quat = wp.array(quat, dtype=wp.quatd, device=dev)
        wd.omega = wp.array(si[:, 6:9], dtype=wp.vec3d, device=dev)
        nan33 = np.full((n, 3, 3), np.nan, np.float32)
        wd.rot = wp.array(nan33, dtype=wp.mat33, device=dev)
        wd.spin = _vec3(np.full((n, 3), np.nan), dev)
        wd.seg_rest0 = wp.full((n, 12), np.nan, dtype=float, device=dev)
        wd.seg_rest = wp.full((n, 12), np.nan, dtype=float, device=dev)
        wd.locked = wp.zeros((n, 12), dtype=wp.int32, device=dev)
        wd.lock_rest = wp.full((n, 12), np.nan, dtype=float, device=dev)
        nframes = self._max_steps() // rec_every + 1 if rec_every else 1
        wd.mu_rec = wp.full((n, nframes if rec_every else 1, 4), wp.vec3(np.nan), dtype=wp.vec3, device=dev)
        wd.snap = wp.full((n, max(n_snap, 1), nm.n_nodes if n_snap else 1), wp.vec3(np.nan), dtype=wp.vec3,
                          device=dev)
        return wd

    def _states(self, n: int):
        dev, nm = self.device, self.model
        a = _types.State()
        a.x = _vec3(np.broadcast_to(nm.x0, (n, nm.n_nodes, 3)), dev)
        a.v = _vec3(np.broadcast_to(nm.v0, (n, nm.n_nodes, 3)), dev)
        a.xc = wp.zeros((n, nm.n_nodes), dtype=wp.vec3, device=dev)
        # the second buffer is poisoned: anything the kernels fail to write stays NaN
        b = _types.State()
        b.x = wp.full((n, nm.n_nodes), wp.vec3(np.nan), dtype=wp.vec3, device=dev)
        b.v = wp.full((n, nm.n_nodes), wp.vec3(np.nan), dtype=wp.vec3, device=dev)
        b.xc = wp.full((n, nm.n_nodes), wp.vec3(np.nan), dtype=wp.vec3, device=dev)
        return a, b

    def batch(self, scenarios, *, record_mu: bool = False, record_rate: float = 10.0,
              snapshot_times=()) -> Batch:
        """A steppable set of worlds on this simulator's device (validated ``(n, 18)`` scenarios)."""
        scen = SPACE.validate(scenarios, what="scenarios")
        rec_every, snap_steps = self._recording(record_mu, record_rate, snapshot_times)
        return Batch(self, scen, rec_every, snap_steps)

    def _recording(self, record_mu, record_rate, snapshot_times):
        cfg = self.cfg
        dt = cfg.integrator.dt
        rec_every = 0
        if record_mu:
            if not (np.isfinite(record_rate) and 0 < record_rate <= 1.0 / dt):
                raise ValueError(f"record_rate = {record_rate} Hz is invalid: allowed (0, {1.0 / dt:g}] Hz")
            rec_every = max(1, int(round(1.0 / (record_rate * dt))))
        snap_t = np.atleast_1d(np.asarray(snapshot_times, dtype=float))
        if snap_t.size and (not np.all(np.isfinite(snap_t)) or snap_t.min() < 0
                            or snap_t.max() > cfg.mission.t_max):
            raise ValueError(f"snapshot_times = {snap_t.tolist()} are invalid: allowed [0, "
                             f"{cfg.mission.t_max:g}] s")
        snap_steps = np.array([self.model.steps(t) for t in snap_t], dtype=np.int32)
        return rec_every, snap_steps

    def _run_chunk(self, scen, rec_every, snap_steps, keep_final, show) -> Results:
        n = len(scen)
        K = self.cfg.integrator.steps_per_launch
        prefix, prefix_s = self._shared_prefix(rec_every, snap_steps)
        # the step at which each world leaves the shared trajectory (0: stepped from t = 0): thrust-on for
        # those its target leaves alone until then, a stretch of the prefix before it for the others,
        # or, past it, a stretch of the trunk of worlds with the same controls
        join = np.zeros(n, dtype=np.int64)
        group = np.full(n, -1, dtype=np.int64)  # the trunk group of each world (-1: none)
        trunk, shared_world = None, prefix.steps if prefix is not None and prefix_s else 0
        if prefix is not None:
            join = prefix.join_steps(scen)
            on = np.flatnonzero(join == prefix.steps)
            if self.cfg.integrator.shared_trunk and len(on) > 1:
                # one trunk per set of controls that two or more of the worlds at thrust-on share
                ctrl, inv, counts = np.unique(scen[on, 9:18], axis=0, return_inverse=True, return_counts=True)
                shared = counts >= 2
                if shared.any():
                    trunk, trunk_s = self._trunk(prefix, rec_every, snap_steps, ctrl[shared])
                    prefix_s += trunk_s
                if trunk is not None:
                    shared_world += trunk.world_steps if trunk_s else 0
                    gid = np.where(shared, np.cumsum(shared) - 1, -1)[inv.reshape(-1)]
                    rows = on[gid >= 0]
                    group[rows] = gid[gid >= 0]
                    join[rows] += K * trunk.depth(SPACE.to_si(scen[rows])[:, 0:3], group[rows])
        if self.device == "cpu" and self.kernel != "fused":
            nthreads = self.cfg.integrator.cpu_threads or os.cpu_count() or 1
        else:  # one GPU stream; Warp's CPU tile arena (fused kernel) is not safe across threads
            nthreads = 1
        nlanes = max(1, min(nthreads, n))
        # each lane (CPU threads) its share of the rows in the order in which they join, dealt in turn,
        # so that the rows a shared trajectory spares are spread over the lanes; a lane's rows are
        # ordered by the step at which they join
        by_join = np.argsort(join, kind="stable")
        lane_rows = [by_join[k::nlanes] for k in range(nlanes)]
        max_steps = self._max_steps()
        bar = None
        if show:
            from tqdm.auto import tqdm
            bar = tqdm(total=nlanes * max_steps, desc=f"{n} worlds on {self.device}", unit="step",
                       unit_scale=True, leave=False)
        bar_lock = threading.Lock()

        timing = {"step_s": 0.0, "score_s": 0.0, "steps": 0}
        # on a GPU the host scores the worlds that have finished while the device steps the others
        pool = self.hull_pool()
        scorer = pool or (_hullpool.HullThread() if self.device != "cpu" else None)

        def lane(k):
            t0 = time.perf_counter()
            rows = lane_rows[k]
            js, gs = join[rows], group[rows]
            b = Batch(self, scen[rows], rec_every, snap_steps)
            if js[-1] > 0:  # some worlds start from the shared trajectory
                if js[0] > 0:
                    prefix.seat(b, int(js[0]))
                else:
                    b.active = int((js == 0).sum())
                if bar is not None:
                    with bar_lock:
                        bar.update(b.steps)
            last = None  # the phases after the launch before the last one issued
            while b.steps < max_steps:
                # the rows that leave the shared trajectory here join the batch
                while b.active < b.n and js[b.active] == b.steps:
                    G = b.steps
                    c = int((js == G).sum())
                    if G <= prefix.steps:
                        prefix.admit(b, b.active, b.active + c, G)
                    else:
                        trunk.admit(b, b.active, b.active + c, (G - prefix.steps) // K,
                                    gs[b.active:b.active + c])
                n_adv = K if b.active == b.n else min(K, int(js[b.active]) - b.steps)
                b.advance(n_adv)
                if bar is not None:
                    with bar_lock:
                        bar.update(n_adv)
                # one read of the phases per launch, for both uses, one launch behind: the device
                # runs the launch just issued while the host waits for the one before and scores
                # (a frozen world stays frozen, so at worst one launch of frozen worlds is issued)
                now = b.phases_later()
                frozen = None if last is None else last() == _types.PHASE_FROZEN
                last = now
                if frozen is None:
                    continue
                if frozen.all():
                    break
                if scorer is not None:
                    b.prescore(scorer, frozen)
            t1 = time.perf_counter()
            if bar is not None:
                with bar_lock:
                    bar.update(max(0, max_steps - b.steps))
            r = b.results(keep_final, scorer)
            with bar_lock:
                timing["step_s"] = max(timing["step_s"], t1 - t0)
                timing["score_s"] = max(timing["score_s"], time.perf_counter() - t1)
                timing["steps"] = max(timing["steps"], b.steps)
            return r

        try:
            if nlanes == 1:
                parts = [lane(0)]
            else:
                with ThreadPoolExecutor(max_workers=nlanes) as ex:
                    parts = list(ex.map(lane, range(nlanes)))
        finally:
            if scorer is not None and scorer is not pool:
                scorer.close()
        if bar is not None:
            bar.close()
        res = Results.concatenate(parts).take(np.argsort(np.concatenate(lane_rows)))
        timing["step_s"] += prefix_s
        res.meta.update(timing)
        on_step = prefix.steps if prefix is not None else 0
        at_on = join >= on_step if on_step else np.zeros(n, dtype=bool)
        res.meta.update({"prefix_s": prefix_s, "prefix_worlds": int(at_on.sum()), "prefix_steps": on_step,
                         "trunk_worlds": int((at_on & (join > on_step)).sum()),
                         "checkpoint_worlds": int(((join > 0) & ~at_on).sum()),
                         "trunk_steps": int((join[at_on] - on_step).sum()),
                         "shared_steps": int(join.sum()), "shared_world_steps": shared_world})
        return res


def _kept(cache: dict, key, compute):
    """(cache[key], seconds this call spent computing it), computed by ``compute()`` on first use."""
    if key in cache:
        return cache[key], 0.0
    t0 = time.perf_counter()
    cache[key] = compute()
    return cache[key], time.perf_counter() - t0


class Batch:
    """A set of worlds on one device that can be stepped, inspected and scored.

    ``advance(n)`` steps every world n times (finished worlds stay frozen); ``state()`` returns the
    latest node positions and velocities; ``results()`` scores the worlds as they stand.
    """

    def __init__(self, sim: Simulator, scen: np.ndarray, rec_every: int = 0,
                 snap_steps: np.ndarray | None = None):
        snap_steps = np.zeros(0, np.int32) if snap_steps is None else snap_steps
        self.sim = sim
        self.scen = scen
        self.n = len(scen)
        self.rec_every = rec_every
        self.n_snap = len(snap_steps)
        self._snap_steps = np.asarray(snap_steps, dtype=np.int64)
        self.m = sim._device_model(rec_every, snap_steps)
        self.wd = sim._world_data(scen, rec_every, len(snap_steps))
        self.a, self.b = sim._states(self.n)
        self.steps = 0
        self.active = self.n  # rows [0, active) are stepped; the others wait to join (warpnet.prefix.Trunk)
        self._graphs: dict = {}
        self.fused = sim.kernel == "fused"
        # the fused kernel's attitude-ahead buffers (allocated on first use; _attitude): the next one to
        # fill, the steps of the last one filled (None: start from wd.quat) and, on a GPU, the second
        # stream and the events after the launches that read each
        self._atts = None
        self._att_slot = 0
        self._att_from = None
        self._side = None
        self._att_read = [None, None]
        # whether the targets' attitude is stepped: not for the shared world of warpnet.prefix (contact
        # off, its target out of reach), whose fused launches then skip the attitude ahead
        self.pose = True
        # (kernels.fused.Samples, every) while the shared world's fused launches sample its states
        self.samples = None
        self._npt = sim._nodes_per_thread() if self.fused else 1
        self._prescored = np.zeros(self.n, dtype=bool)  # worlds whose hull prescore() has started
        self._phase_host = None  # pinned buffers of phases_later()
        self._phase_slot = 0
        self._hull_jobs: list = []
        if self._npt == 0:
            raise ValueError(f"integrator.kernel = 'fused': a net of {sim.model.n_nodes} nodes does not fit "
                             "one block of at most 1,024 threads at 1-4 nodes per thread, or its links "
                             "admit no lane assignment (warpnet.model._lanes); use 'reference' or 'auto'")
        if self.fused and self.device == "cpu" and not wp.config.enable_cpu_blocks:
            raise ValueError("integrator.kernel = 'fused' on the CPU needs "
                             "warp.config.enable_cpu_blocks = True")

    @property
    def device(self) -> str:
        return self.sim.device

    def advance(self, n_steps: int) -> None:
        """Step every world n_steps times (CPU: one launch; CUDA: captured graphs plus single steps)."""
        n_steps = int(n_steps)
        if n_steps <= 0:
            return
        nn = self.sim.model.n_nodes
        if self.fused:
            K = self.sim.cfg.integrator.steps_per_launch
            for lo, hi in _fused.launch_spans(self.steps, n_steps, K, self.rec_every, self._snap_steps):
                att = self._attitude(hi - lo)
                _fused.launch_fused(self.m, self.wd, self.a, att, self.active, nn, hi - lo, self._npt,
                                    self.device, self.sim.cfg.integrator.fast_math, self.samples)
                self._attitude_used(hi - lo)
        elif self.device == "cpu":
            _integrate.launch_rollout(self.m, self.wd, self.a, self.b, self.active, n_steps, self.device)
            if n_steps % 2:
                self.a, self.b = self.b, self.a
        else:
            K = self.sim.cfg.integrator.steps_per_launch
            for _ in range(n_steps // K):
                wp.capture_launch(self._graph(K))
            for _ in range(n_steps % K):
                _integrate.launch_step(self.m, self.wd, self.a, self.b, self.active, nn, self.device)
                self.a, self.b = self.b, self.a
        if self.active < self.n and self.pose and not self.fused:  # the rows waiting to join: their
            # attitude keeps in step (the fused path's attitude_ahead advances them)
            wp.launch(_kprefix.attitude_advance, dim=self.n - self.active,
                      inputs=[self.m, self.wd, self.active, n_steps], device=self.device,
                      block_dim=_types.world_block(self.device))
        self.steps += n_steps

    def _attitude(self, n_steps: int) -> _fused.Attitude:
        """The target attitude of every world for the next fused launch of n_steps steps
        (``attitude_ahead``, into the one of two buffers that the launch before the last read). It
        goes on from the last launch's buffer, so that on a GPU it runs on a second stream while that
        launch runs. The shared world (``pose`` off: contact off) gets a buffer nothing reads."""
        if self._atts is None:
            K = self.sim.cfg.integrator.steps_per_launch
            self._atts = [_fused.attitude_buffers(self.n, K, self.device)
                          for _ in range(2 if self.pose else 1)]
        if not self.pose:
            return self._atts[0]
        d = self._att_slot
        src, dst = self._atts[1 - d], self._atts[d]
        from_wd = self._att_from is None
        args = [self.m, self.wd, src, 0 if from_wd else self._att_from, int(from_wd), dst, n_steps,
                self.active]
        block = _types.world_block(self.device)
        if self.device == "cpu":
            wp.launch(_fused.attitude_ahead, dim=self.n, inputs=args, device=self.device, block_dim=block)
            return dst
        main = wp.get_stream(self.device)
        if self._side is None:
            self._side = wp.Stream(self.device)
        # dst was last read by the launch before the last one (long done by now); the first launches
        # and those after a change of the worlds' attitude by the host wait for all of this stream
        if from_wd or self._att_read[d] is None:
            self._side.wait_stream(main)
        else:
            self._side.wait_event(self._att_read[d])
        wp.launch(_fused.attitude_ahead, dim=self.n, inputs=args, device=self.device, block_dim=block,
                  stream=self._side)
        main.wait_event(self._side.record_event())
        return dst

    def _attitude_used(self, n_steps: int) -> None:
        """The fused launch of n_steps that reads the buffer ``_attitude`` returned has been issued."""
        if not self.pose:
            return
        d = self._att_slot
        if self.device != "cpu":
            self._att_read[d] = wp.get_stream(self.device).record_event()
        self._att_from = n_steps
        self._att_slot = 1 - d

    def _graph(self, K: int):
        key = (id(self.a.x), K, self.active)
        if key not in self._graphs:
            nn, n = self.sim.model.n_nodes, self.active
            wp.load_module(_integrate, device=self.device)
            with wp.ScopedCapture(device=self.device) as cap:
                for _ in range(K // 2):
                    _integrate.launch_step(self.m, self.wd, self.a, self.b, n, nn, self.device)
                    _integrate.launch_step(self.m, self.wd, self.b, self.a, n, nn, self.device)
            self._graphs[key] = cap.graph
        return self._graphs[key]

    def frozen(self) -> np.ndarray:
        """Which worlds are frozen (finished: their state is final), (n,) bool."""
        return self.wd.phase.numpy() == _types.PHASE_FROZEN

    def phases_later(self):
        """The worlds' phases after the launches issued so far, read without waiting for them: a
        function that returns them as (n,) int32 (on a GPU it waits for those launches only, not for
        any issued after this call)."""
        if self.device == "cpu":  # the launches have run
            ph = self.wd.phase.numpy().copy()
            return lambda: ph
        if self._phase_host is None:
            self._phase_host = [wp.empty(self.n, dtype=int, device="cpu", pinned=True) for _ in range(2)]
        # two host buffers: the one returned here is not written again before the next call's
        host = self._phase_host[self._phase_slot]
        self._phase_slot = 1 - self._phase_slot
        wp.copy(host, self.wd.phase, stream=wp.get_stream(self.device))
        ev = wp.get_stream(self.device).record_event()

        def read():
            wp.synchronize_event(ev)
            return host.numpy().copy()
        return read

    def done(self) -> bool:
        """Every world is frozen."""
        return bool(self.frozen().all())

    def prescore(self, scorer, frozen: np.ndarray | None = None) -> None:
        """Start the convex hulls of the worlds frozen since the last call (their state is final) on
        ``scorer`` (a ``hullpool.HullPool`` or ``HullThread``), in groups of at least a tenth of the
        batch or, towards the end, as many as are still running (so that few hulls are left for after
        the last step); each group copies its worlds' positions back. ``results()`` then waits for them
        instead of computing them. ``frozen``: ``frozen()`` if just read."""
        frozen = self.frozen() if frozen is None else frozen
        new = frozen & ~self._prescored
        if new.sum() < max(1, min(self.n // 10, int((~frozen).sum()))):
            return
        idx = np.flatnonzero(new)
        rows = wp.indexedarray(self.a.x, [wp.array(idx.astype(np.int32), dtype=int, device=self.device)])
        knots = rows.numpy()[:, : self.sim.model.n_knots].astype(np.float64)
        self._prescored[idx] = True
        self._hull_jobs += [(idx[sl], job) for sl, job in scorer.map(knots)]

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Latest node positions and velocities, (n, n_nodes, 3) float32 (copies: on the CPU Warp's
        ``numpy()`` is a view that the next step would overwrite)."""
        return self.a.x.numpy().copy(), self.a.v.numpy().copy()

    def set_state(self, x: np.ndarray, v: np.ndarray) -> None:
        """Overwrite the latest node positions and velocities (n, n_nodes, 3). A position that changes
        loses its summation compensation; unchanged nodes keep theirs (so that a round trip through
        ``state()`` leaves the trajectory bit-identical)."""
        shape = (self.n, self.sim.model.n_nodes, 3)
        x, v = np.asarray(x, np.float32), np.asarray(v, np.float32)
        if x.shape != shape or v.shape != shape:
            raise ValueError(f"state must have shape {shape}; got {x.shape} and {v.shape}")
        same = np.all(x == self.a.x.numpy(), axis=-1, keepdims=True)
        self.a.xc.assign(np.where(same, self.a.xc.numpy(), 0.0).astype(np.float32))
        self.a.x.assign(x)
        self.a.v.assign(v)

    def load_rows(self, src: Batch, rows: np.ndarray) -> None:
        """Overwrite worlds ``rows`` of this batch (at the same step as ``src``) with every world of
        ``src``: their state (with its Kahan compensations) and all per-world data. Consecutive rows
        (a batch ordered by join step has them) are copied on the device; others through the host."""
        rows = np.asarray(rows)
        if src.steps != self.steps or len(rows) != src.n:
            raise ValueError(f"load_rows: {src.n} worlds at step {src.steps} into {len(rows)} rows at step "
                             f"{self.steps}")
        pairs = [(getattr(self.a, k), getattr(src.a, k)) for k in ("x", "v", "xc")]
        pairs += [(getattr(self.wd, k), getattr(src.wd, k)) for k in _types.WorldData.vars]
        lo = int(rows[0]) if len(rows) else 0
        consecutive = np.array_equal(rows, np.arange(lo, lo + len(rows)))
        self._att_from = None  # their attitude changes: the next attitude_ahead starts from wd
        for dst, s in pairs:
            if consecutive:
                wp.copy(dst[lo:lo + len(rows)], s)
            else:
                d = dst.numpy().copy()
                d[rows] = s.numpy()
                dst.assign(d)

    def world(self) -> dict[str, np.ndarray]:
        """Per-world phase machine and target attitude as NumPy arrays."""
        wd = self.wd
        return {k: getattr(wd, k).numpy().copy() for k in (
            "step", "phase", "status", "open_step", "close_step", "end_step", "bad", "quat", "omega",
            "seg_rest0", "seg_rest", "locked", "lock_rest")}

    def results(self, keep_final: bool = False, scorer=None) -> Results:
        """Score the worlds as they stand (call once every world is frozen); ``scorer``: where the hulls
        not computed yet (``prescore``) are computed (else here)."""
        sim, wd = self.sim, self.wd
        cfg, nm = sim.cfg, sim.model
        dt = cfg.integrator.dt
        scen = self.scen
        phase = wd.phase.numpy()
        status = wd.status.numpy().astype(np.int64)
        # a world that has not reached its t_end (step budget exhausted) is reported as diverged
        status[phase != _types.PHASE_FROZEN] |= 4
        ok = (status & 4) == 0

        def steps_to_t(a):
            a = a.numpy().astype(float)
            return np.where(a >= 0, a * dt, np.nan)

        t_open, t_close, t_end = steps_to_t(wd.open_step), steps_to_t(wd.close_step), steps_to_t(wd.end_step)
        x = self.a.x.numpy().astype(np.float64)
        knots = x[:, : nm.n_knots]
        vol, area = np.full(self.n, np.nan), np.full(self.n, np.nan)
        rest = ~self._prescored
        pts = np.where(ok[rest, None, None], knots[rest], np.nan)
        jobs = list(self._hull_jobs)  # prescore(): the hulls of worlds that finished early
        if scorer is not None and rest.sum() >= 8:
            jobs += [(np.flatnonzero(rest)[sl], job) for sl, job in scorer.map(pts)]
        else:
            vol[rest], area[rest] = hulls(pts)
        for idx, job in jobs:
            try:
                vol[idx], area[idx] = job.result()
            except Exception:  # a hull worker failed (warpnet.hullpool): its hulls are computed here
                vol[idx], area[idx] = hulls(knots[idx])
        vol[~ok] = area[~ok] = np.nan
        w = nm.knot_mass / nm.knot_mass.sum()
        com = np.einsum("k,nkd->nd", w, knots)
        P = SPACE.to_si(scen)[:, 0:3]
        q = np.linalg.norm(com - P, axis=1)
        q[~ok] = np.nan
        j = cqi(vol, area, q, cfg.target)
        locked = wd.locked.numpy().sum(axis=1)
        fuel = 4.0 * cfg.mu.fuel_rate * (t_close - cfg.mission.t_on) * scen[:, 17]
        success = ok & (j < CQI_SUCCESS) & (locked > LOCKS_SUCCESS)
        return Results(
            inputs=scen.copy(), cqi=j, V_n=vol, S_n=area, q_n=q, fuel=fuel, t_open=t_open, t_close=t_close,
            t_end=t_end, locked_pairs=locked, success=success, status=status,
            steps=wd.step.numpy().astype(np.int64),
            mu_positions=wd.mu_rec.numpy().astype(np.float64) if self.rec_every else None,
            snapshots=wd.snap.numpy().astype(np.float64) if self.n_snap else None,
            final_positions=x if keep_final else None,
        )
