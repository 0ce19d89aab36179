"""Configuration of a tether-net capture: frozen dataclasses in SI units.

Every number of ``shared/MODEL.md`` lives here, with its source:
``[src]`` values come from the paper (Liu et al., AIAA Aviation 2025) or from Botta's published net
model; ``[default]`` values were not published and are physically motivated defaults.

A named preset is a function returning a :class:`SimConfig` (:func:`reference`, :func:`small`,
:func:`training`). Derive variants with :func:`dataclasses.replace` or :meth:`SimConfig.replace`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

__all__ = [
    "NetConfig",
    "MaterialConfig",
    "MUConfig",
    "TetherConfig",
    "TargetConfig",
    "ContactConfig",
    "ClosingConfig",
    "MissionConfig",
    "IntegratorConfig",
    "SimConfig",
    "reference",
    "small",
    "training",
    "PRESETS",
    "preset",
]


def _check(cond: bool, name: str, value, allowed: str) -> None:
    if not cond:
        raise ValueError(f"config field {name} = {value!r} is invalid: allowed {allowed}")


def _positive(name: str, value: float) -> None:
    _check(isinstance(value, (int, float)) and math.isfinite(value) and value > 0, name, value, "> 0")


def _nonneg(name: str, value: float) -> None:
    _check(isinstance(value, (int, float)) and math.isfinite(value) and value >= 0, name, value, ">= 0")


@dataclass(frozen=True, kw_only=True)
class NetConfig:
    """Square net geometry."""

    n_side: int = 23
    """Knots per side N (odd, >= 5). [src] 23 (529 knots)."""
    side_length: float = 22.0
    """Side L of the open net, m. [src] 22 m Technora net. Mesh l0 = L / (N - 1)."""
    packed_fraction: float = 0.05
    """Packed knot spacing as a fraction of l0 (flat square at z = 0). [src] 5 %."""

    def __post_init__(self):
        _check(isinstance(self.n_side, int) and self.n_side >= 5 and self.n_side % 2 == 1,
               "net.n_side", self.n_side, "an odd integer >= 5")
        _positive("net.side_length", self.side_length)
        _check(0 < self.packed_fraction < 1, "net.packed_fraction", self.packed_fraction, "in (0, 1)")

    @property
    def mesh(self) -> float:
        """Natural thread length l0, m."""
        return self.side_length / (self.n_side - 1)

    @property
    def n_knots(self) -> int:
        return self.n_side * self.n_side

    @property
    def n_threads(self) -> int:
        return 2 * self.n_side * (self.n_side - 1)


@dataclass(frozen=True, kw_only=True)
class MaterialConfig:
    """Thread material and damping."""

    youngs_modulus: float = 70e9
    """E, Pa. [src] Technora 70 GPa."""
    density: float = 1390.0
    """Thread density, kg/m^3. [src]"""
    thread_diameter: float = 1.0e-3
    """Thread diameter, m. [src] 1 mm."""
    damping_ratio: float = 0.106
    """Damping ratio xi. [src]"""
    damping_model: str = "reduced_mass"
    """'reduced_mass': c = 2 xi sqrt(k mu), mu the reduced mass of the thread's end masses [default];
    'stiffness_proportional': c = 2 xi k / omega1, Botta's variant [src] (over-damped at the highest
    modes; needs about a 3x smaller step)."""
    omega1: float = 757.4
    """First natural frequency for the stiffness-proportional variant, rad/s. [src]"""
    corner_area_factor: float = 2.0
    """Corner-thread cross-section over a net thread's. [src] twice the area."""

    def __post_init__(self):
        for n in ("youngs_modulus", "density", "thread_diameter", "omega1", "corner_area_factor"):
            _positive(f"material.{n}", getattr(self, n))
        _nonneg("material.damping_ratio", self.damping_ratio)
        _check(self.damping_model in ("reduced_mass", "stiffness_proportional"),
               "material.damping_model", self.damping_model, "'reduced_mass' or 'stiffness_proportional'")

    @property
    def thread_area(self) -> float:
        return math.pi * (0.5 * self.thread_diameter) ** 2


@dataclass(frozen=True, kw_only=True)
class MUConfig:
    """Maneuverable units (thrusters at the four corners)."""

    mass: float = 2.0
    """MU mass, kg. [default] (sweep 0.5 to 5 kg; Botta's ballistic corner masses were 0.5 kg [src])."""
    radius: float = 0.10
    """Contact radius of an MU, m. [default]"""
    eject_speed: float = 2.5
    """Ejection speed at t = 0, m/s. [src]"""
    eject_angle_deg: float = 36.87
    """Ejection angle from -k, deg; the in-plane part along the outward diagonal. [src]"""
    fuel_rate: float = 0.0014
    """Propellant per unit impulse, kg/(N s) (1 / (Isp g0), Isp about 73 s). [src]"""

    def __post_init__(self):
        for n in ("mass", "radius", "fuel_rate"):
            _positive(f"mu.{n}", getattr(self, n))
        _nonneg("mu.eject_speed", self.eject_speed)
        _check(0 <= self.eject_angle_deg < 90, "mu.eject_angle_deg", self.eject_angle_deg, "[0, 90)")


@dataclass(frozen=True, kw_only=True)
class TetherConfig:
    """Main tether from the (fixed) chaser to the centre knot."""

    enabled: bool = True
    rest_length: float = 80.0
    """Natural length, m; slack for the default scenarios. [default]"""
    height: float = 0.5
    """Chaser attachment height above the packed net's centre, m. [default] 'just above'."""
    diameter: float = 1.0e-3
    """Tether diameter (same Technora), m; the tether is massless. [default]"""

    def __post_init__(self):
        _positive("tether.rest_length", self.rest_length)
        _positive("tether.diameter", self.diameter)
        _nonneg("tether.height", self.height)


@dataclass(frozen=True, kw_only=True)
class TargetConfig:
    """Cylindrical debris body (Zenit-2 upper stage), CoM fixed, torque-free rotation."""

    length: float = 11.0
    """Cylinder length, m. [src]"""
    diameter: float = 3.9
    """Cylinder diameter, m. [src]"""
    mass: float = 9000.0
    """Mass, kg; only the inertia ratios matter for the prescribed rotation. [default]"""

    def __post_init__(self):
        for n in ("length", "diameter", "mass"):
            _positive(f"target.{n}", getattr(self, n))

    @property
    def radius(self) -> float:
        return 0.5 * self.diameter

    @property
    def volume(self) -> float:
        """V_D = pi R^2 L, m^3 (131.4 for the reference)."""
        return math.pi * self.radius**2 * self.length

    @property
    def area(self) -> float:
        """S_D = 2 pi R L + 2 pi R^2, m^2 (158.7 for the reference)."""
        return 2 * math.pi * self.radius * self.length + 2 * math.pi * self.radius**2

    @property
    def char_length(self) -> float:
        """L_c: minimum distance from CoM to surface, m (= R for the reference)."""
        return min(self.radius, 0.5 * self.length)

    @property
    def inertia(self) -> tuple[float, float, float]:
        """Solid-cylinder principal inertia (I_t, I_t, I_axial), kg m^2. [default]"""
        r, l, m = self.radius, self.length, self.mass
        it = m * (3 * r * r + l * l) / 12.0
        return (it, it, 0.5 * m * r * r)


@dataclass(frozen=True, kw_only=True)
class ContactConfig:
    """Knot/MU spheres against the capped-cylinder SDF of the target."""

    enabled: bool = True
    stiffness: float = 1.0e5
    """Penalty stiffness k_c, N/m. [default] (Botta: 3.6e6 [src], which forces dt < 5e-5 s)."""
    damping_ratio: float = 0.106
    """Normal dashpot c = 2 zeta sqrt(k_c m) per body. [default]"""
    mu_knot: float = 0.152
    """Kinetic friction, aluminium-net. [src] (static 0.19)"""
    mu_mu: float = 0.336
    """Kinetic friction, MU-target. [src]"""
    knot_radius: float | None = None
    """Knot sphere radius, m; None derives it from the interior knot mass at thread density
    (about 7.2 mm for the reference net). [src]"""
    friction_velocity: float = 0.01
    """Regularisation speed of Coulomb friction, m/s; raised per contact to mu F_n dt / m so that the
    explicit step stays stable (the friction force can never reverse the slip within one step). [default]"""

    def __post_init__(self):
        _positive("contact.stiffness", self.stiffness)
        _nonneg("contact.damping_ratio", self.damping_ratio)
        _nonneg("contact.mu_knot", self.mu_knot)
        _nonneg("contact.mu_mu", self.mu_mu)
        _positive("contact.friction_velocity", self.friction_velocity)
        if self.knot_radius is not None:
            _positive("contact.knot_radius", self.knot_radius)


@dataclass(frozen=True, kw_only=True)
class ClosingConfig:
    """Winch-driven closing line through 12 perimeter anchors, and pair locking."""

    law: str = "winch"
    """'winch': each of the 12 segments is a tension-only spring whose rest length shrinks at
    reel_speed from its length at t_close down to zero, its tension capped at `max_tension` (the
    winch stalls) [default; the source's reel law was not published]. 'constant_force': Botta's
    constant pull of `pull_force` on each unlocked pair [src]."""
    stiffness: float = 1.0e4
    """Closing-segment stiffness, N/m. [default]"""
    damping_ratio: float = 0.106
    """Closing-segment and lock-link damping ratio (reduced mass of the two anchors). [default]"""
    reel_speed: float = 2.0
    """Rest-length shrink rate of each segment, m/s. [default]"""
    max_tension: float | None = 22.0
    """Winch stall tension per segment, N (None: uncapped, as MODEL.md literally specifies). [default]
    Uncapped, a segment of a net wrapped on the target keeps stretching while its rest length reels
    in: 0.8 m over rest is 8 kN on gram-scale anchors (the 1 mm line breaks near 2.7 kN), knots whip
    into the target at 70 m/s and 252 of the 2,500 Fixed-Control scenarios of benchmarks/cases.py
    diverged on an H100 (4 of 8 of them re-run on the CPU too; none with the cap). 22 N equals
    Botta's constant pull [src]."""
    pull_force: float = 22.0
    """Constant-force law: 2 m_corner L / T^2 with m_corner = 0.5 kg, L = 22 m, T = 1 s, N. [src]"""
    lock_distance: float = 1.0
    """A pair locks once closer than this, m; it stays locked. [src]"""
    lock_stiffness: float = 1.0e4
    """Tension-only link that holds a locked pair, N/m. [default] ('stiff'; bounded by the step.)
    Its natural length is the pair's separation at locking, so it holds the pair without the
    impulsive k * 1 m = 1e4 N jerk a zero-length link would apply to gram-scale knots."""
    anchor_fractions: tuple[float, float] = (1.0 / 3.0, 2.0 / 3.0)
    """Side anchors at the knots nearest these fractions of each side. [src]"""

    def __post_init__(self):
        _check(self.law in ("winch", "constant_force"), "closing.law", self.law,
               "'winch' or 'constant_force'")
        for n in ("stiffness", "reel_speed", "lock_distance", "lock_stiffness"):
            _positive(f"closing.{n}", getattr(self, n))
        if self.max_tension is not None:
            _positive("closing.max_tension", self.max_tension)
        _nonneg("closing.pull_force", self.pull_force)
        _nonneg("closing.damping_ratio", self.damping_ratio)
        a, b = self.anchor_fractions
        _check(0 < a < b < 1, "closing.anchor_fractions", self.anchor_fractions, "0 < a < b < 1")


@dataclass(frozen=True, kw_only=True)
class MissionConfig:
    """Timeline and closing-plane triggers."""

    t_on: float = 15.0
    """Thrusters on, s. [src]"""
    open_offset: float = 5.5
    """t_open plane height above the target CoM, m: MU centroid z < Z_D + 5.5. [src]"""
    close_offset: float = 5.5
    """t_close plane depth below the target CoM, m: MUs z < Z_D - 5.5. [src]"""
    close_timeout: float = 10.0
    """t_close at the latest t_on + this, s. [src]"""
    capture_duration: float = 10.0
    """t_end = t_close + this, s. [src]"""
    close_trigger: str = "all"
    """'all': every MU below the close plane [src, default]; 'centroid': the MU centroid (earlier code)."""

    def __post_init__(self):
        _nonneg("mission.t_on", self.t_on)
        _positive("mission.close_timeout", self.close_timeout)
        _positive("mission.capture_duration", self.capture_duration)
        _check(self.close_trigger in ("all", "centroid"), "mission.close_trigger", self.close_trigger,
               "'all' or 'centroid'")

    @property
    def t_max(self) -> float:
        """Latest possible t_end, s."""
        return self.t_on + self.close_timeout + self.capture_duration


@dataclass(frozen=True, kw_only=True)
class IntegratorConfig:
    """Explicit fixed-step integration (semi-implicit Euler, float32)."""

    dt: float = 1.0e-4
    """Step, s. Chosen by the convergence study in docs/timestep.md (stability limit about 1.7e-4 s
    for the reference net)."""
    max_speed: float = 500.0
    """A node faster than this, m/s, marks its world diverged (explicit blow-up precedes NaN)."""
    steps_per_launch: int = 1000
    """Steps per CPU launch / per captured CUDA graph (even; 0.1 s at the default step)."""
    max_batch: int = 32768
    """Larger batches are run in consecutive chunks of this many worlds."""
    cpu_threads: int = 0
    """CPU worker threads launching independent chunks of worlds; 0 = one per core."""
    kernel: str = "auto"
    """Stepping kernels: 'reference' (one thread per node, state in global memory, two launches per
    step; on the CPU one thread per world), 'fused' (one block per world, state on chip, one launch
    per steps_per_launch; CUDA, or the CPU with warp.config.enable_cpu_blocks; bit-identical results,
    the faster ones on a GPU: benchmarks/NOTES.md), or 'auto' ('fused' on CUDA where the net fits one
    block and its links have a lane assignment, else 'reference')."""
    nodes_per_thread: int = 0
    """Fused kernel: nodes per thread (1-4); 0 = automatic (1: the fastest on an H100, see
    benchmarks/NOTES.md; more only where a net's block would exceed 1,024 threads)."""
    shared_prefix: bool = True
    """Step the free flight before thrust-on once per run and start every world at t_on from that
    state, where its target provably cannot act before t_on (no contact, t_open not crossed:
    ``Simulator.run``); the other worlds run from t = 0. Results are bit-identical either way."""
    shared_trunk: bool = True
    """With ``shared_prefix``, go on with a shared trajectory past t_on for every set of controls that
    two or more worlds of a run share (one in Fixed-Control studies; one per row of B in an all-input
    Saltelli design): each world joins the batch at the first launch after which its target could act
    on its set's trajectory (warpnet.prefix). Results are bit-identical either way."""
    fast_math: bool = False
    """Fused kernel on CUDA: approximate float32 square roots and divisions (``--use_fast_math``:
    about 2 ulp, denormals flushed to zero) instead of IEEE-rounded ones, whose slow-path branches
    serialise the link forces. Results then differ from the reference kernels by rounding, not bit
    for bit (benchmarks/NOTES.md has the speed and the agreement). No effect on the CPU."""

    def __post_init__(self):
        _positive("integrator.dt", self.dt)
        _check(self.dt <= 1e-2, "integrator.dt", self.dt, "<= 1e-2 s")
        _positive("integrator.max_speed", self.max_speed)
        _check(isinstance(self.steps_per_launch, int) and self.steps_per_launch >= 2
               and self.steps_per_launch % 2 == 0, "integrator.steps_per_launch", self.steps_per_launch,
               "an even integer >= 2")
        _check(isinstance(self.max_batch, int) and self.max_batch >= 1, "integrator.max_batch",
               self.max_batch, "an integer >= 1")
        _check(isinstance(self.cpu_threads, int) and self.cpu_threads >= 0, "integrator.cpu_threads",
               self.cpu_threads, "an integer >= 0")
        _check(self.kernel in ("auto", "reference", "fused"), "integrator.kernel", self.kernel,
               "'auto', 'reference' or 'fused'")
        _check(isinstance(self.nodes_per_thread, int) and 0 <= self.nodes_per_thread <= 4,
               "integrator.nodes_per_thread", self.nodes_per_thread, "an integer in 0..4")
        _check(isinstance(self.fast_math, bool), "integrator.fast_math", self.fast_math, "True or False")
        _check(isinstance(self.shared_prefix, bool), "integrator.shared_prefix", self.shared_prefix,
               "True or False")
        _check(isinstance(self.shared_trunk, bool), "integrator.shared_trunk", self.shared_trunk,
               "True or False")


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    """Everything that defines a capture simulation, apart from the 18 scenario inputs."""

    name: str = "reference"
    net: NetConfig = field(default_factory=NetConfig)
    material: MaterialConfig = field(default_factory=MaterialConfig)
    mu: MUConfig = field(default_factory=MUConfig)
    tether: TetherConfig = field(default_factory=TetherConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    closing: ClosingConfig = field(default_factory=ClosingConfig)
    mission: MissionConfig = field(default_factory=MissionConfig)
    integrator: IntegratorConfig = field(default_factory=IntegratorConfig)

    def replace(self, **groups) -> SimConfig:
        """Copy with fields replaced; a group may be given as a dict of its fields, e.g.
        ``cfg.replace(integrator={"dt": 5e-5})``."""
        kw = {}
        for k, v in groups.items():
            cur = getattr(self, k)
            kw[k] = dataclasses.replace(cur, **v) if isinstance(v, dict) else v
        return dataclasses.replace(self, **kw)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> SimConfig:
        types = {f.name: f.type for f in dataclasses.fields(cls)}
        groups = {"net": NetConfig, "material": MaterialConfig, "mu": MUConfig, "tether": TetherConfig,
                  "target": TargetConfig, "contact": ContactConfig, "closing": ClosingConfig,
                  "mission": MissionConfig, "integrator": IntegratorConfig}
        kw = {}
        for k, v in d.items():
            if k not in types:
                raise ValueError(f"unknown config group {k!r}; allowed {sorted(types)}")
            if k in groups:
                v = dict(v)
                if "anchor_fractions" in v:
                    v["anchor_fractions"] = tuple(v["anchor_fractions"])
                kw[k] = groups[k](**v)
            else:
                kw[k] = v
        return cls(**kw)


def reference() -> SimConfig:
    """The paper's net: 23 x 23 knots, 22 m Technora, 2 kg MUs, Zenit-2 target, full physics."""
    return SimConfig(name="reference")


def small() -> SimConfig:
    """A 7 x 7 test net (6 m, same 1 m mesh and material) for fast tests; same timeline and target."""
    return SimConfig(name="small", net=NetConfig(n_side=7, side_length=6.0))


def training() -> SimConfig:
    """LOWER FIDELITY, for RL: the reference net with E / 10, contact stiffness / 5 and a 4x
    larger step (4e-4 s).

    Softer threads stretch more (about 10x the strain under the same load) and knots sink deeper into
    the target; CQI and timings differ from the reference. Use it to train, never to report physics.
    """
    return SimConfig(
        name="training",
        material=MaterialConfig(youngs_modulus=7e9),
        contact=ContactConfig(stiffness=2e4),
        integrator=IntegratorConfig(dt=4e-4, steps_per_launch=250),
    )


PRESETS = {"reference": reference, "small": small, "training": training}


def preset(name: str) -> SimConfig:
    """A named preset: one of :data:`PRESETS`."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; allowed {sorted(PRESETS)}")
    return PRESETS[name]()
