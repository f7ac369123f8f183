"""Layout guidance: steer the reverse chain towards rooms that fit together.

Ours, not the paper's. The room network's raw layouts overlap (mean pairwise room IoU 6.5 %)
because its sampled centres are under-dispersed (docs/results.md, "What limits the room
model"); the clean-up after sampling can push rooms apart, but the network never sees the
result, so the layout it leaves is ragged. Guidance acts inside the chain instead, in the way
physics guidance of scene diffusion does (PhyScene, CVPR 2024) and "projected" diffusion
samplers do: at every reverse step the network's clean estimate x_0 of the room centres is
moved by a few gradient steps of a layout energy, and the reverse step x_t -> x_{t-1} is taken
from the moved estimate, so the next network call adapts labels, shapes and the other rooms
to it. No retraining.

The energy, on the axis-aligned bounding boxes of the rooms (centre + the decoded shape's
extent, metres), over pairs of slots i < j:

* overlap: 1/2 w_i w_j max(0, min_a d_ij^a)^2, with d_ij^a = min(hi_i^a - lo_j^a,
  hi_j^a - lo_i^a) the depth of penetration along axis a (the distance one box must move to
  clear the other); its gradient is the minimum translation that separates two boxes, so a
  step of ``overlap`` removes that fraction of every penetration (both rooms move);
* attraction (``attract`` > 0): 1/2 p_ij sum_a max(0, -d_ij^a)^2, pulling rooms the network
  believes connected (p_ij = p(e_ij = 1 | G_t)) until their boxes touch; with
  ``contact_range`` > 0 also any two rooms whose boxes face each other (overlap along one axis)
  across a gap narrower than that (p_ij = 1): rooms of a building share their walls;
* gravity (``gravity`` > 0): 1/2 w_i |c_i - c_bar|^2 towards the occupancy-weighted mean
  centre c_bar of the layout, so that, against the overlap term, rooms pack;
* region (``inside`` > 0, with a :class:`RegionField`): the boxes of the new and the partly
  seen rooms pulled into a region, in completion the reference footprint (the nearest
  training layout aligned to the seen rooms, with them; :mod:`sgpredict.rooms.candidates`).
  Each of a box's corners and edge midpoints that lies outside the region by s > 0 (its
  signed distance) pulls the box along the inward normal; a step of ``inside`` moves the box
  by that fraction of the mean pull.

w_i is the network's belief that slot i holds a room, 1 - p(empty | G_t). Shapes are only read
(decoded with the shape autoencoder, no gradient): the network itself reshapes the rooms.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import shapely
import torch
from shapely.geometry.base import BaseGeometry
from torch import Tensor

from .encoding import CENTRE_SCALE, symmetric_from_upper

#: The setting ``RoomPredictor.use_guidance()`` (``--guide``) applies: every overlap removed,
#: connected and facing rooms (gap < 1 m) pulled together, 10 gradient steps per reverse step,
#: at every step (docs/results.md, "Unconditioned generation").
DEFAULT_GUIDANCE: dict[str, float] = {
    "overlap": 1.0,
    "attract": 1.0,
    "contact_range": 1.0,
    "iterations": 10,
}

#: The settings of completion's guidance: half the gradient steps per reverse step (on the
#: first 192 masked validation inputs, union steps of the last 10 reverse steps: FID 16.3 with
#: 10 iterations, 15.2 with 5, 17.5 with 2 and 17.1 with 1), and the new and partly seen rooms
#: pulled into the reference footprint where the predictor has one (``inside``: the
#: ``guide`` footprint prior; on the 500 masked validation inputs partial-room IoU 0.594 ->
#: 0.618, docs/results.md).
COMPLETION_GUIDANCE: dict[str, float] = {**DEFAULT_GUIDANCE, "iterations": 5, "inside": 1.0}

#: Decoder of shape codes: (R, D) codes in the room model's space -> (R, P, 2) room-centred
#: boundary points in metres.
DecodeCodes = Callable[[Tensor], Tensor]


@dataclass(frozen=True)
class RegionField:
    """The signed distance to a region (metres, > 0 outside, < 0 inside) on a square grid,
    one grid per batch row, with its gradient: what the ``inside`` term of
    :class:`LayoutGuidance` pulls rooms towards. A row without a region is inside
    everywhere (no pull)."""

    #: (B, 3, H, W): the signed distance and its x and y derivatives at the cell centres
    values: Tensor
    #: (B, 2) metres: (x, y) of cell centre [0, 0]; cells are ``cell`` metres, x along W
    origin: Tensor
    cell: float

    @classmethod
    def from_regions(
        cls,
        regions: Sequence[BaseGeometry | None],
        cell: float = 0.25,
        margin: float = 6.0,
    ) -> RegionField:
        """The field of each of ``regions`` (shapely geometries in the frame of the room
        centres, metres; None: no region) over its bounds grown by ``margin``."""
        spans = [r.bounds for r in regions if r is not None and not r.is_empty]
        extent = max((max(b[2] - b[0], b[3] - b[1]) for b in spans), default=0.0)
        n = int(np.ceil((extent + 2 * margin) / cell)) + 1
        values = np.zeros((len(regions), 3, n, n), dtype=np.float32)
        values[:, 0] = -1.0
        origin = np.zeros((len(regions), 2), dtype=np.float32)
        for b, region in enumerate(regions):
            if region is None or region.is_empty:
                continue
            x0, y0, _, _ = region.bounds
            origin[b] = (x0 - margin, y0 - margin)
            ticks = np.arange(n) * cell
            xs, ys = np.meshgrid(origin[b, 0] + ticks, origin[b, 1] + ticks)  # (H, W)
            dist = shapely.distance(region.boundary, shapely.points(xs, ys))
            sdf = np.where(shapely.contains_xy(region, xs, ys), -dist, dist)
            dy, dx = np.gradient(sdf, cell)
            values[b] = np.stack([sdf, dx, dy])
        return cls(torch.from_numpy(values), torch.from_numpy(origin), float(cell))

    def repeat_each(self, k: int) -> RegionField:
        """Each row repeated ``k`` times in a row (the candidates of one input)."""
        return replace(
            self,
            values=self.values.repeat_interleave(k, dim=0),
            origin=self.origin.repeat_interleave(k, dim=0),
        )

    def sample(self, points: Tensor) -> tuple[Tensor, Tensor]:
        """Signed distance (B, M) and its gradient (B, M, 2) at ``points`` (B, M, 2) metres
        (bilinear; beyond the grid its border values)."""
        H, W = self.values.shape[-2:]
        rel = (points - self.origin[:, None, :].to(points)) / self.cell  # (B, M, 2) cells
        size = torch.tensor([W - 1, H - 1], dtype=points.dtype, device=points.device)
        grid = (2.0 * rel / size - 1.0)[:, :, None, :]  # (B, M, 1, 2) in [-1, 1]
        out = torch.nn.functional.grid_sample(
            self.values.to(points), grid, mode="bilinear", padding_mode="border",
            align_corners=True,
        )[..., 0]  # fmt: skip  # (B, 3, M)
        return out[:, 0], out[:, 1:].transpose(1, 2)


def _box_points(centres: Tensor, lo: Tensor, hi: Tensor) -> Tensor:
    """The corners and edge midpoints (B, N, 8, 2) of the boxes centres + [lo, hi]."""
    mid = (lo + hi) / 2.0
    xs = torch.stack([lo[..., 0], mid[..., 0], hi[..., 0]], dim=-1)  # (B, N, 3)
    ys = torch.stack([lo[..., 1], mid[..., 1], hi[..., 1]], dim=-1)
    pick = [(0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (1, 2), (0, 2), (0, 1)]
    pts = torch.stack([torch.stack([xs[..., a], ys[..., b]], dim=-1) for a, b in pick], dim=2)
    return centres[:, :, None, :] + pts


def _box_differences(centres: Tensor, lo: Tensor, hi: Tensor) -> tuple[Tensor, Tensor]:
    """hi_i - lo_j and hi_j - lo_i (B, N, N, 2) of the boxes centres + [lo, hi] (B, N, 2):
    their minimum is the penetration depth of boxes i and j along each axis."""
    a_lo, a_hi = centres + lo, centres + hi  # (B, N, 2)
    return a_hi[:, :, None] - a_lo[:, None, :], a_hi[:, None, :] - a_lo[:, :, None]


def _occupied_mean(centres: Tensor, occ: Tensor) -> Tensor:
    """The mean centre (B, 1, 2) of the occupied slots, ``occ`` (B, N, 1)."""
    total = occ.sum(dim=1, keepdim=True).clamp_min(1e-6)  # (B, 1, 1)
    return (occ * centres).sum(dim=1, keepdim=True) / total


@dataclass
class LayoutGuidance:
    """The layout energy's gradient step on the centres of a clean estimate x_0.

    ``overlap``: fraction of each box penetration removed per step (0..1); ``attract``: the
    same for the gap between boxes of believed-connected rooms; ``last_fraction``: guidance
    acts in the last this-fraction of the reverse steps (1 = all), and not in the last
    ``free_fraction`` of them (0 = none: the network alone finishes the layout);
    ``iterations``: gradient steps per reverse step.
    """

    decode: DecodeCodes
    overlap: float = 1.0
    attract: float = 0.0
    gravity: float = 0.0
    contact_range: float = 0.0
    inside: float = 0.0
    region: RegionField | None = None
    last_fraction: float = 1.0
    free_fraction: float = 0.0
    iterations: int = 1
    centre_scale: float = CENTRE_SCALE

    def __post_init__(self) -> None:
        terms = (self.overlap, self.attract, self.gravity, self.inside)
        if not all(0.0 <= v <= 1.0 for v in terms):
            raise ValueError("overlap, attract, gravity and inside must lie in [0, 1]")
        if not 0.0 <= self.free_fraction <= self.last_fraction <= 1.0:
            raise ValueError("need 0 <= free_fraction <= last_fraction <= 1")
        if self.iterations < 1:
            raise ValueError("iterations must be >= 1")

    def active(self, step: int, num_steps: int) -> bool:
        """Whether reverse step ``step`` (num_steps - 1 .. 0) is guided."""
        on = self.overlap > 0 or self.attract > 0 or self.gravity > 0 or self.pulls_inside
        return on and self.free_fraction * num_steps <= step < self.last_fraction * num_steps

    @property
    def pulls_inside(self) -> bool:
        """Whether the region term acts (``inside`` > 0 and a :attr:`region` is given)."""
        return self.inside > 0 and self.region is not None

    def within(self, region: RegionField | None) -> LayoutGuidance:
        """This guidance with the region term's field ``region`` (one row per sample)."""
        return replace(self, region=region)

    def region_step(self, centres: Tensor, lo: Tensor, hi: Tensor) -> Tensor:
        """The move (B, N, 2) metres of each box centres + [lo, hi] of one region step: the
        mean over its 8 boundary points of -``inside`` s+ grad s / |grad s| (s: the signed
        distance to :attr:`region`, s+ = max(s, 0))."""
        assert self.region is not None
        B, N = centres.shape[:2]
        pts = _box_points(centres, lo, hi).reshape(B, N * 8, 2)
        dist, grad = self.region.sample(pts)  # (B, N*8), (B, N*8, 2)
        normal = grad / grad.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        pull = -(dist.clamp_min(0.0)[..., None] * normal)  # (B, N*8, 2)
        return self.inside * pull.reshape(B, N, 8, 2).mean(dim=2)

    def boxes(self, geometry: Tensor) -> tuple[Tensor, Tensor]:
        """Offsets (B, N, 2) of each room's box corners from its centre, metres: lo, hi."""
        B, N, G = geometry.shape
        with torch.no_grad():
            pts = self.decode(geometry[..., 2:].reshape(B * N, G - 2))  # (B*N, P, 2)
        pts = pts.reshape(B, N, -1, 2).to(geometry.dtype)
        return pts.min(dim=2).values, pts.max(dim=2).values

    def energy(
        self,
        centres: Tensor,
        lo: Tensor,
        hi: Tensor,
        occupancy: Tensor,
        edge_belief: Tensor,
        fixed: Tensor | None = None,
        cohesion: bool = False,
    ) -> Tensor:
        """Layout energy (scalar) of centres (B, N, 2) m, box offsets lo / hi (B, N, 2),
        occupancy (B, N) in [0, 1] and pair beliefs edge_belief (B, N, N), symmetric: the
        overlap term, or with ``cohesion`` the attraction and gravity terms. Pairs of one
        ``fixed`` (B, N) room and a free one count twice (the free one takes the whole step),
        pairs of two fixed rooms not at all."""
        w, upper = self.pair_weights(occupancy, fixed)
        return self._energy(centres, lo, hi, occupancy, edge_belief, w, upper, cohesion)

    @staticmethod
    def pair_weights(occupancy: Tensor, fixed: Tensor | None) -> tuple[Tensor, Tensor]:
        """The weight (B, N, N) of each pair i < j in :meth:`energy` (zero for i >= j) and the
        upper-triangle mask (N, N) bool; they do not change while the centres move."""
        N = occupancy.shape[1]
        upper = torch.triu(torch.ones(N, N, dtype=torch.bool, device=occupancy.device), 1)
        w = occupancy[:, :, None] * occupancy[:, None, :] * upper  # (B, N, N)
        if fixed is not None:
            free = (~fixed).to(w.dtype)  # (B, N)
            n_free = free[:, :, None] + free[:, None, :]  # (B, N, N): 2, 1 or 0 free rooms
            w = w * torch.where(n_free > 1.5, 1.0, 2.0 * n_free)
        return w, upper

    def _energy(
        self,
        centres: Tensor,
        lo: Tensor,
        hi: Tensor,
        occupancy: Tensor,
        edge_belief: Tensor,
        w: Tensor,
        upper: Tensor,
        cohesion: bool,
    ) -> Tensor:
        """:meth:`energy` with the pair weights ``w`` (B, N, N) and ``upper`` (N, N) given."""
        # d[b, i, j, a]: penetration depth of boxes i and j along axis a (< 0: apart by -d)
        d = torch.minimum(*_box_differences(centres, lo, hi))  # (B, N, N, 2)
        pen = d.min(dim=-1).values.clamp_min(0.0)  # (B, N, N)
        if not cohesion:
            return self.overlap * 0.5 * (w * pen.pow(2)).sum()
        e = centres.new_zeros(())
        if self.attract > 0:
            gap = (-d).clamp_min(0.0)  # (B, N, N, 2)
            pull = self._pull(d, gap, edge_belief)  # (B, N, N)
            e = e + self.attract * 0.5 * (pull * w * upper * gap.pow(2).sum(dim=-1)).sum()
        if self.gravity > 0:
            occ = occupancy[..., None]  # (B, N, 1)
            mean = _occupied_mean(centres, occ).detach()  # (B, 1, 2)
            # a step (0.5 x gradient) moves a room this fraction of the way to the mean
            e = e + self.gravity * (occ * (centres - mean).pow(2)).sum()
        return e

    def _pull(self, d: Tensor, gap: Tensor, edge_belief: Tensor) -> Tensor:
        """The attraction weight (B, N, N) of each pair: the edge belief, raised to 1 for rooms
        that face each other across a gap narrower than ``contact_range`` (apart along x while
        overlapping along y, or the other way round). ``d`` and ``gap`` (B, N, N, 2)."""
        if self.contact_range <= 0:
            return edge_belief
        narrow = (gap > 0) & (gap < self.contact_range)  # (B, N, N, 2)
        facing = (narrow & (d.flip(-1) > 0)).any(dim=-1)  # (B, N, N)
        return torch.maximum(edge_belief, facing.to(edge_belief.dtype))

    def gradient(
        self,
        centres: Tensor,
        lo: Tensor,
        hi: Tensor,
        occupancy: Tensor,
        edge_belief: Tensor,
        w: Tensor,
        cohesion: bool,
    ) -> Tensor:
        """The gradient (B, N, 2) of :meth:`_energy` with respect to ``centres``, in closed
        form (the energy is piecewise quadratic in the centres; autograd of the same energy
        gives the same values, at several times the cost on the small tensors of a layout).

        Both box differences behind d_ij^a move with c_i - c_j, with sign s_ij^a = +1 where
        hi_i - lo_j is the smaller one and -1 where hi_j - lo_i is (0 at a tie, as autograd's
        split of the minimum gives). With F_ij^a = dE / dd_ij^a, the gradient on c_i is
        sum_j s_ij^a F_ij^a - sum_j s_ji^a F_ji^a.
        """
        first, second = _box_differences(centres, lo, hi)  # (B, N, N, 2) each
        d = torch.minimum(first, second)  # (B, N, N, 2)
        sign = torch.sign(second - first)  # (B, N, N, 2): dd_ij / dc_i
        if not cohesion:
            depth, axis = d.min(dim=-1)  # (B, N, N) each
            pen = depth.clamp_min(0.0)
            on_axis = torch.nn.functional.one_hot(axis, 2).to(d.dtype)  # (B, N, N, 2)
            force = (self.overlap * w * pen)[..., None] * on_axis  # (B, N, N, 2)
        else:
            force = torch.zeros_like(d)
            if self.attract > 0:
                gap = (-d).clamp_min(0.0)  # (B, N, N, 2)
                pull = self._pull(d, gap, edge_belief)  # (B, N, N)
                force = force - (self.attract * pull * w)[..., None] * gap
        on_c = force * sign  # (B, N, N, 2)
        grad = on_c.sum(dim=2) - on_c.sum(dim=1)  # (B, N, 2)
        if cohesion and self.gravity > 0:
            occ = occupancy[..., None]  # (B, N, 1)
            mean = _occupied_mean(centres, occ)  # (B, 1, 2)
            grad = grad + 2.0 * self.gravity * occ * (centres - mean)
        return grad

    def __call__(
        self,
        x0: Tensor,
        occupancy: Tensor,
        edge_belief: Tensor,
        step: int,
        num_steps: int,
        fixed: Tensor | None = None,
        held: Tensor | None = None,
    ) -> Tensor:
        """The guided clean estimate (B, N, 2 + D): centres moved, codes unchanged.

        ``x0`` (B, N, 2 + D) in the model's frame (centres / :data:`CENTRE_SCALE`),
        ``occupancy`` (B, N), ``edge_belief`` (B, P) over the upper-triangle pairs; rooms
        marked ``fixed`` (B, N) bool (the input rooms of a completion) push but never move
        under the pair terms; the region term moves every room but those marked ``held``
        (B, N) bool (the observed rooms of a completion: a partly seen room is pulled into the
        region too)."""
        if not self.active(step, num_steps):
            return x0
        lo, hi = self.boxes(x0)
        belief = symmetric_from_upper(edge_belief, x0.shape[1]).to(x0.dtype)  # (B, N, N)
        occ = occupancy.to(x0.dtype)
        c = x0[..., :2].detach() * self.centre_scale  # (B, N, 2) metres
        # cohesion first, overlap last: the estimate handed on has the overlaps resolved
        terms = ([True] if self.attract > 0 or self.gravity > 0 else []) + [False]
        w, _ = self.pair_weights(occ, fixed)  # (B, N, N): the same every step
        for _ in range(self.iterations):
            if self.pulls_inside:
                move = self.region_step(c, lo, hi)  # (B, N, 2)
                if held is not None:
                    move = move.masked_fill(held[..., None], 0.0)
                c = c + move
            for cohesion in terms:
                grad = self.gradient(c, lo, hi, occ, belief, w, cohesion)  # (B, N, 2)
                if fixed is not None:
                    grad = grad.masked_fill(fixed[..., None], 0.0)
                # a unit step removes each pair's penetration (or gap) once over: both
                # rooms move half
                c = c - 0.5 * grad
        out = x0.clone()
        out[..., :2] = c.detach() / self.centre_scale
        return out
