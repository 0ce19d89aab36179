"""The net model: topology, lumped masses, links, anchors and the packed initial state (docs/physics.md).

Built once from a :class:`~warpnet.config.SimConfig`, shared by all worlds. Node order: the N*N knots
(index r*N + c), then MU1..MU4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import SimConfig

__all__ = ["NetModel", "Links", "MU_SIGNS"]

MU_SIGNS = np.array([[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]])
"""Outward diagonal signs (s_x, s_y) of MU1..MU4 (MODEL.md section 3)."""

MAX_LINKS = 4  # interior knot: 4 threads; edge: 3; corner: 2 threads + corner thread; MU: 1
LANES = 2  # links a node owns at most (the fused kernel, _lanes)


def _lanes(i: np.ndarray, j: np.ndarray, n_nodes: int) -> list[tuple[int, int]] | None:
    """Each link once (the fused kernel): link e = (i[e], j[e]) is evaluated by one end, its owner o,
    in one of o's LANES lanes s; the other end p takes the negated force (bit for bit the force
    evaluated from p's side) from lane s of o, its incoming lane s. Each node has at most one owned
    and one incoming link per lane, so that a node reads an incoming force at a place known at
    compile time. Returns (owner, lane) per link, or None where the greedy assignment (in link order,
    then in reversed order) finds none; on the N x N grid with its corner threads the x threads take
    lane 0 and the y threads lane 1."""
    for order in (range(len(i)), range(len(i) - 1, -1, -1)):
        own = np.zeros((n_nodes, LANES), dtype=bool)
        inc = np.zeros((n_nodes, LANES), dtype=bool)
        out: list[tuple[int, int] | None] = [None] * len(i)
        for e in order:
            a, b = int(i[e]), int(j[e])
            for o, p, s in ((a, b, 0), (a, b, 1), (b, a, 0), (b, a, 1)):
                if a != b and not own[o, s] and not inc[p, s]:
                    own[o, s] = inc[p, s] = True
                    out[e] = (o, s)
                    break
            else:
                break
        else:
            return out  # type: ignore[return-value]
    return None


@dataclass(frozen=True)
class Links:
    """Every tension-only link of the net once: end nodes i, j, natural length, stiffness, damping."""

    i: np.ndarray
    j: np.ndarray
    rest: np.ndarray
    k: np.ndarray
    c: np.ndarray


class NetModel:
    """Topology and constants of one net, shared by all worlds.

    Attributes (NumPy, float64 unless noted): ``mass`` (n_nodes,), ``links`` (:class:`Links`),
    ``nbr`` (n_nodes, 4) int neighbour table with -1 padding and matching ``nbr_rest/k/c``,
    ``anchors`` (12,) ring of closing anchors, ``corner_knots`` (4,), ``centre_knot``,
    ``x0``/``v0`` (n_nodes, 3) packed initial state with the MU ejection velocities.
    """

    def __init__(self, cfg: SimConfig):
        self.cfg = cfg
        net, mat, mu = cfg.net, cfg.material, cfg.mu
        n = net.n_side
        self.n_side = n
        self.n_knots = n * n
        self.n_nodes = self.n_knots + 4
        self.mesh = net.mesh
        area = mat.thread_area

        # --- links: net threads along grid lines, then the four corner threads -----------------
        idx = np.arange(self.n_knots).reshape(n, n)  # [r, c]
        hi = np.concatenate([idx[:, :-1].ravel(), idx[:-1, :].ravel()])
        hj = np.concatenate([idx[:, 1:].ravel(), idx[1:, :].ravel()])
        self.corner_knots = np.array([idx[0, 0], idx[0, n - 1], idx[n - 1, 0], idx[n - 1, n - 1]])
        mus = self.n_knots + np.arange(4)
        li = np.concatenate([hi, self.corner_knots])
        lj = np.concatenate([hj, mus])
        n_thr = len(hi)
        rest = np.concatenate([np.full(n_thr, self.mesh), np.full(4, math.sqrt(2.0) * self.mesh)])
        link_area = np.concatenate([np.full(n_thr, area), np.full(4, mat.corner_area_factor * area)])
        k = mat.youngs_modulus * link_area / rest

        # --- lumped masses: each end node carries half of every link attached to it --------------
        link_mass = mat.density * link_area * rest
        mass = np.zeros(self.n_nodes)
        np.add.at(mass, li, 0.5 * link_mass)
        np.add.at(mass, lj, 0.5 * link_mass)
        mass[mus] += mu.mass
        self.mass = mass
        self.thread_mass = mat.density * area * self.mesh

        if mat.damping_model == "reduced_mass":
            red = mass[li] * mass[lj] / (mass[li] + mass[lj])
            c = 2.0 * mat.damping_ratio * np.sqrt(k * red)
        else:
            c = 2.0 * mat.damping_ratio * k / mat.omega1
        self.links = Links(li, lj, rest, k, c)

        self._gather()

        # --- closing anchors: corners and the knots nearest 1/3 and 2/3 of each side -------------
        fa, fb = cfg.closing.anchor_fractions
        a1 = int(round(fa * (n - 1)))
        a2 = int(round(fb * (n - 1)))
        if not (0 < a1 < a2 < n - 1):
            raise ValueError(f"net.n_side = {n} leaves no distinct side anchors at fractions {fa}, {fb}")
        e = n - 1
        ring_rc = [(0, 0), (0, a1), (0, a2), (0, e), (a1, e), (a2, e), (e, e), (e, a2), (e, a1), (e, 0),
                   (a2, 0), (a1, 0)]
        self.anchor_index = (a1, a2)
        self.anchors = np.array([idx[r, c_] for r, c_ in ring_rc], dtype=np.int32)
        self.anchor_slot = -np.ones(self.n_nodes, dtype=np.int32)
        self.anchor_slot[self.anchors] = np.arange(12, dtype=np.int32)
        self._closing_damping()

        # --- packed initial state and MU ejection ------------------------------------------------
        s = net.packed_fraction * self.mesh
        rr, cc = np.divmod(np.arange(self.n_knots), n)
        x0 = np.zeros((self.n_nodes, 3))
        x0[: self.n_knots, 0] = cc * s
        x0[: self.n_knots, 1] = rr * s
        x0[mus, :2] = x0[self.corner_knots, :2] + s * MU_SIGNS
        v0 = np.zeros((self.n_nodes, 3))
        a = math.radians(mu.eject_angle_deg)
        v0[mus, 0] = mu.eject_speed * math.sin(a) * MU_SIGNS[:, 0] / math.sqrt(2.0)
        v0[mus, 1] = mu.eject_speed * math.sin(a) * MU_SIGNS[:, 1] / math.sqrt(2.0)
        v0[mus, 2] = -mu.eject_speed * math.cos(a)
        self.x0, self.v0 = x0, v0
        interior = 4 * 0.5 * self.thread_mass
        self._contact((3.0 * interior / (4.0 * math.pi * mat.density)) ** (1.0 / 3.0))

        # --- main tether from the chaser to the centre knot -------------------------------------
        self.centre_knot = int(idx[(n - 1) // 2, (n - 1) // 2])
        tc = cfg.tether
        self.tether_anchor = np.array([x0[self.centre_knot, 0], x0[self.centre_knot, 1], tc.height])
        tk = mat.youngs_modulus * math.pi * (0.5 * tc.diameter) ** 2 / tc.rest_length
        self.tether_k = tk
        self.tether_c = 2.0 * mat.damping_ratio * math.sqrt(tk * mass[self.centre_knot])

    @classmethod
    def from_links(cls, cfg: SimConfig, *, n_knots: int, x0, v0, mass, links: Links, anchors=None,
                   centre_knot: int = 0, knot_radius: float | None = None) -> NetModel:
        """A custom particle-link system on the same kernels (verification tests, other topologies).

        Nodes are ``n_knots`` knots followed by the 4 MUs (they may be unlinked). ``anchors``: 12 node
        indices of the closing ring (default: knot 0 twelve times; only used once closing starts).
        The tether (if enabled in ``cfg``) attaches ``centre_knot`` to a point ``tether.height`` above it.
        """
        self = cls.__new__(cls)
        self.cfg = cfg
        self.n_side = 0
        self.n_knots = int(n_knots)
        self.n_nodes = self.n_knots + 4
        self.mesh = cfg.net.mesh
        self.thread_mass = 0.0
        self.x0 = np.array(x0, dtype=float).reshape(self.n_nodes, 3)
        self.v0 = np.array(v0, dtype=float).reshape(self.n_nodes, 3)
        self.mass = np.array(mass, dtype=float).reshape(self.n_nodes)
        if np.any(self.mass <= 0):
            raise ValueError("every node mass must be > 0")
        self.links = links
        self.corner_knots = np.zeros(4, dtype=int)
        self.anchors = np.zeros(12, dtype=np.int32) if anchors is None else np.asarray(anchors, np.int32)
        if self.anchors.shape != (12,):
            raise ValueError(f"anchors must be 12 node indices; got shape {self.anchors.shape}")
        self.anchor_index = (0, 0)
        self.anchor_slot = -np.ones(self.n_nodes, dtype=np.int32)
        if anchors is not None:
            self.anchor_slot[self.anchors] = np.arange(12, dtype=np.int32)
        self._gather()
        self._closing_damping()
        ct = cfg.contact
        self._contact(ct.knot_radius if knot_radius is None else knot_radius)
        self.centre_knot = int(centre_knot)
        tc, mat = cfg.tether, cfg.material
        self.tether_anchor = self.x0[self.centre_knot] + np.array([0.0, 0.0, tc.height])
        self.tether_k = mat.youngs_modulus * math.pi * (0.5 * tc.diameter) ** 2 / tc.rest_length
        self.tether_c = 2.0 * mat.damping_ratio * math.sqrt(self.tether_k * self.mass[self.centre_knot])
        return self

    # --- construction helpers --------------------------------------------------------------------
    def _gather(self) -> None:
        """Per-node link table (both directions of every link), padded with -1: in lane order
        (``_lanes``) where the net has one, else in link order."""
        L = self.links
        deg = np.bincount(np.concatenate([L.i, L.j]), minlength=self.n_nodes)
        width = max(MAX_LINKS, int(deg.max()) if len(deg) else 1)
        lanes = _lanes(L.i, L.j, self.n_nodes)
        self.lanes_ok = lanes is not None
        nbr = -np.ones((self.n_nodes, width), dtype=np.int32)
        nrest, nk, nc = (np.zeros((self.n_nodes, width)) for _ in range(3))
        self.own_other = -np.ones((self.n_nodes, LANES), dtype=np.int32)
        self.own_rest, self.own_k, self.own_c = (np.zeros((self.n_nodes, LANES)) for _ in range(3))
        self.in_src = -np.ones((self.n_nodes, LANES), dtype=np.int32)
        fill = np.zeros(self.n_nodes, dtype=int)
        for e, (a, b, r_, k_, c_) in enumerate(zip(L.i, L.j, L.rest, L.k, L.c, strict=True)):
            if lanes is not None:
                o, s = lanes[e]
                p = b if o == a else a
                self.own_other[o, s], self.in_src[p, s] = p, o
                self.own_rest[o, s], self.own_k[o, s], self.own_c[o, s] = r_, k_, c_
                slots = ((o, s, p), (p, LANES + s, o))
            else:
                slots = ((a, fill[a], b), (b, fill[b], a))
                fill[a] += 1
                fill[b] += 1
            for node, col, other in slots:
                nbr[node, col], nrest[node, col], nk[node, col], nc[node, col] = other, r_, k_, c_
        self.nbr, self.nbr_rest, self.nbr_k, self.nbr_c = nbr, nrest, nk, nc

    def _closing_damping(self) -> None:
        ma, mb = self.mass[self.anchors], self.mass[np.roll(self.anchors, -1)]
        red = ma * mb / (ma + mb)
        cl = self.cfg.closing
        self.seg_c = 2.0 * cl.damping_ratio * np.sqrt(cl.stiffness * red)
        self.lock_c = 2.0 * cl.damping_ratio * np.sqrt(cl.lock_stiffness * red)

    def _contact(self, derived_knot_radius: float | None) -> None:
        ct, mu = self.cfg.contact, self.cfg.mu
        self.knot_radius = (ct.knot_radius if ct.knot_radius is not None
                            else derived_knot_radius if derived_knot_radius is not None else 7.2e-3)
        mus = self.n_knots + np.arange(4)
        self.radius = np.full(self.n_nodes, self.knot_radius)
        self.radius[mus] = mu.radius
        self.friction = np.full(self.n_nodes, ct.mu_knot)
        self.friction[mus] = ct.mu_mu
        self.contact_c = 2.0 * ct.damping_ratio * np.sqrt(ct.stiffness * self.mass)

    # --- derived -------------------------------------------------------------------------------
    @property
    def knot_mass(self) -> np.ndarray:
        return self.mass[: self.n_knots]

    @property
    def net_mass(self) -> float:
        return float(self.knot_mass.sum())

    def steps(self, t: float) -> int:
        """Integer step count of a time, s."""
        return int(round(t / self.cfg.integrator.dt))

    def highest_frequency(self) -> float:
        """Gershgorin upper bound on the highest natural frequency of the links, rad/s."""
        load = np.zeros(self.n_nodes)
        np.add.at(load, self.links.i, self.links.k)
        np.add.at(load, self.links.j, self.links.k)
        return float(np.sqrt(np.max(2.0 * load / self.mass)))

    def potential_energy(self, x: np.ndarray) -> np.ndarray:
        """Elastic energy of the net links (no tether, closing or contact), J; x: (..., n_nodes, 3)."""
        L = self.links
        d = np.linalg.norm(x[..., L.j, :] - x[..., L.i, :], axis=-1)
        return 0.5 * np.sum(L.k * np.maximum(d - L.rest, 0.0) ** 2, axis=-1)
