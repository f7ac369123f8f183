"""Zero-shot partial conditioning of the room diffusion (paper, "Partial Conditioning").

At every reverse step the state is the mask mix

    G_t = m * G_t^known + m' * rho(G_t^unknown, G_0^partial) + (1 - m - m') * G_t^unknown

where ``G_t^unknown`` is the network's sample, ``G_t^known ~ q(G_t | G_0 = known)`` is the
known part re-noised to the current level (discrete parts by replacement only, never masked),
``m`` marks what is known and ``m'`` the partially explored rooms. Concretely:

* observed (fully explored) rooms: label, centre and shape code are known (``m``);
* partial rooms: during most steps only the centre is conditioned (the centre of the seen part;
  the paper's, :attr:`Condition.pin_partial_centres`; observation conditioning leaves it free);
  in the last :attr:`Condition.rho_steps` steps of the 1,000-step chain (the noise levels of
  training timesteps below ``rho_steps * T / 1000``; with a respaced chain, the steps that fall
  in that range, at least the final one) their whole geometry is replaced by ``rho``:
  decode the sampled boundary, take the union with the observed partial polygon and re-encode
  (see :class:`UnionOperator`);
* labels are known for observed and partial rooms whose label is not null; null labels are
  predicted;
* edges: every pair of two observed rooms is known (present or absent); an observed connection
  that involves a partial room is known to be present; every other pair is predicted;
* all other slots (the unseen rooms or empty padding) are sampled freely.

No retraining is involved: the same network runs; only the state between steps is edited.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import shapely
import torch
from shapely.affinity import translate as shapely_translate
from shapely.geometry.base import BaseGeometry
from torch import Tensor

from ..errors import InputError
from ..geometry.polygons import clean_polygon, drop_collinear, following, to_shapely
from ..schema import SceneGraph
from .encoding import (
    CENTRE_SCALE,
    EMPTY_LABEL,
    UNKNOWN_LABEL,
    ShapeCodecLike,
    label_index,
    scene_origin,
    upper_triangle,
)
from .model import GraphState, RoomDiffusion, labels_to_continuous

#: The paper applies rho in the last 10 denoising steps.
DEFAULT_RHO_STEPS = 10

#: Observation conditioning (ours) applies rho in the last 200 steps of the 1,000-step chain
#: (the last fifth of the respaced steps: 4 of a completion's 20), so that the network redraws
#: the rest of the layout around the completed partial rooms (the first 192 masked validation
#: inputs, 50 steps, 10 guidance iterations: FID 17.8 with 10, 17.5 with 100, 16.3 with 200;
#: docs/results.md).
OBSERVATION_RHO_STEPS = 200

#: Respaced reverse steps of a completion under observation conditioning, at most the model's
#: default (generation and zero-shot completion keep the model's default, 50 for the bundled
#: one). On the 500 masked validation inputs, 20 to 50 steps are level within the spread of two
#: sampling seeds (FID 12.3-13.9, footprint IoU 0.38-0.40), and 10 steps break the room graph
#: (degree MMD x0.01 0.54 against 0.02-0.05); 20 keeps twice the knee's steps, so that the
#: three candidates of a best-of-3 completion cost about what one did at 30 (docs/results.md).
OBSERVATION_STEPS = 20

#: How a completion is conditioned on its input: ``zero-shot`` (the paper's replacement of the
#: known parts at every reverse step, any model) or ``observation`` (a conditional model is
#: also told what is known, :mod:`sgpredict.rooms.observation`; the replacement stays).
CONDITIONINGS: tuple[str, ...] = ("observation", "zero-shot")

#: The frame a completion with a frontier (an input with a partly seen room) is sampled in:
#: ``reference``, centred on the bounding box of its reference footprint (the training layout
#: that best fits the input's rooms, with them: an estimate of the whole building, whose
#: centre generation's frame is); ``seen``, centred on the seen outlines. The network spreads
#: the new rooms about the frame's centre, and the seen outlines' centre lies a median 3.4 m
#: from the building's, the reference footprint's 2.2 m (masked validation inputs). An input
#: without a partly seen room, or without a reference, is centred on its seen outlines.
FRAMES: tuple[str, ...] = ("reference", "seen")


def has_frontier(scene: SceneGraph) -> bool:
    """Whether ``scene`` has a partly seen room: a frontier the building goes on beyond."""
    return any(r.status == "partial" for r in scene.rooms)


def frame_origin(scene: SceneGraph, footprint: BaseGeometry | None) -> np.ndarray | None:
    """The ``reference`` frame's centre (2,) of ``scene`` (metres, its coordinates): the
    bounding-box centre of its reference ``footprint``; None (the seen frame) when it has no
    frontier (:func:`has_frontier`) or no footprint is given."""
    if footprint is None or footprint.is_empty or not has_frontier(scene):
        return None
    x0, y0, x1, y1 = footprint.bounds
    return np.array([(x0 + x1) / 2.0, (y0 + y1) / 2.0])


def resolve_conditioning(conditioning: str | None, conditional_model: bool) -> str:
    """The conditioning a completion uses: ``conditioning``, or None for the model's own
    (``observation`` for a conditional model, ``zero-shot`` otherwise). InputError for an
    unknown name or for ``observation`` with an unconditional model."""
    if conditioning is None:
        return "observation" if conditional_model else "zero-shot"
    if conditioning not in CONDITIONINGS:
        raise InputError(
            f"unknown conditioning {conditioning!r}; choose one of {', '.join(CONDITIONINGS)}"
        )
    if conditioning == "observation" and not conditional_model:
        raise InputError(
            "conditioning 'observation' needs a conditional room model; this checkpoint is "
            "unconditional (use --conditioning zero-shot)"
        )
    return conditioning


def conditioning_meta(conditioning: str, cfg_scale: float, conditional_model: bool) -> dict:
    """The metadata entries that say how a completion was conditioned: none for an
    unconditional model (always zero-shot), else the conditioning (and its guidance scale)."""
    if not conditional_model:
        return {}
    if conditioning != "observation":
        return {"conditioning": conditioning}
    return {"conditioning": conditioning, "cfg_scale": float(cfg_scale)}


@dataclass
class Condition:
    """Masks and clean values of a batch of partial room graphs (slot layout of the predictor).

    Shapes: N slots, P = N(N-1)/2 upper-triangle pairs, G = 2 + D geometry channels.
    """

    known_rooms: Tensor  # (B, N) bool: observed rooms (geometry known), m on geometry
    partial_rooms: Tensor  # (B, N) bool: partially seen rooms, m' on geometry
    known_labels: Tensor  # (B, N) bool: label given (observed or partial, not null)
    labels0: Tensor  # (B, N) int64 clean labels (anything where not known)
    geometry0: Tensor  # (B, N, G) clean geometry; for partial rooms the seen part's
    known_edges: Tensor  # (B, P) bool
    edges0: Tensor  # (B, P) int64 {0, 1}
    rho: Callable[[Tensor, Tensor], Tensor] | None = None
    rho_steps: int = DEFAULT_RHO_STEPS
    #: Replace partial rooms' centres by the seen part's outside the rho steps (the paper's).
    #: Observation conditioning (ours) leaves them to the network, which is told the seen
    #: outline: a partly seen room's centre is not its seen part's, and pinning it there grows
    #: the completed room around the seen part (masked validation inputs: FID 21.2 pinned,
    #: 17.8 free, both with rho in the last step).
    pin_partial_centres: bool = True

    @staticmethod
    def concat(conditions: list[Condition]) -> Condition:
        """One batch from several conditions (e.g. of different scenes), in order."""
        first = conditions[0]

        def cat(name: str) -> Tensor:
            return torch.cat([getattr(c, name) for c in conditions], dim=0)

        rhos = [c.rho for c in conditions]
        rho = None
        if any(r is not None for r in rhos):
            template = next(r for r in rhos if r is not None)
            observed: list[dict[int, np.ndarray]] = []
            avoid: list[dict[int, BaseGeometry]] = []
            for c, r in zip(conditions, rhos, strict=True):
                b = c.known_rooms.shape[0]
                observed.extend(r.observed if r is not None else [{} for _ in range(b)])
                avoid.extend(r.avoid if r is not None else [{} for _ in range(b)])
            rho = UnionOperator(template.codec, observed, template.to_polygon, avoid)
        return Condition(
            known_rooms=cat("known_rooms"),
            partial_rooms=cat("partial_rooms"),
            known_labels=cat("known_labels"),
            labels0=cat("labels0"),
            geometry0=cat("geometry0"),
            known_edges=cat("known_edges"),
            edges0=cat("edges0"),
            rho=rho,
            rho_steps=first.rho_steps,
            pin_partial_centres=first.pin_partial_centres,
        )

    def clean_state(self, model: RoomDiffusion) -> GraphState:
        v = model.variant
        labels = self.labels0.clamp_min(0)
        return GraphState(
            labels=labels if v.discrete_labels else labels_to_continuous(labels),
            geometry=self.geometry0,
            edges=self.edges0 if v.discrete_edges else 2.0 * self.edges0.float() - 1.0,
        )

    def mix(
        self,
        model: RoomDiffusion,
        state: GraphState,
        level: int,
        procs: dict,
        generator: torch.Generator | None,
        final_steps: bool,
    ) -> GraphState:
        """Equation (d): the sampled ``state`` at noise level ``level`` (-1 = clean) with the
        known parts replaced by their re-noised values and, in the final steps, the partial
        rooms' geometry replaced by rho."""
        known = model.noised_like(self.clean_state(model), level, procs, generator)
        out = state.clone()
        dev = out.geometry.device
        # Labels (B, N[, 18]).
        lab_m = self.known_labels.to(dev)
        if model.variant.discrete_labels:
            out.labels = torch.where(lab_m, known.labels, out.labels)
        else:
            out.labels = torch.where(lab_m[..., None], known.labels, out.labels)
        # Geometry (B, N, G): observed rooms completely; partial rooms by their centre only
        # (when pinned).
        geo_m = self.known_rooms.to(dev)[..., None].expand_as(out.geometry).clone()
        if self.pin_partial_centres:
            geo_m[..., :2] |= self.partial_rooms.to(dev)[..., None]
        if final_steps and self.rho is not None and bool(self.partial_rooms.any()):
            geo_m[..., :2] &= ~self.partial_rooms.to(dev)[..., None]
            out.geometry = torch.where(geo_m, known.geometry, out.geometry)
            rho_geom = self.rho(out.geometry, self.partial_rooms)  # (B, N, G)
            pm = self.partial_rooms.to(dev)[..., None]
            out.geometry = torch.where(pm, rho_geom, out.geometry)
        else:
            out.geometry = torch.where(geo_m, known.geometry, out.geometry)
        # Edges (B, P).
        out.edges = torch.where(self.known_edges.to(dev), known.edges, out.edges)
        return out


#: m^2 of overlap with the other rooms traded against 1 m of shift away from the least one.
SHIFT_COST = 0.1
#: Whether :func:`shift_to_contain` keeps a partial room out of the other input rooms (read at
#: every call; False gives the least shift alone, as an ablation).
SHIFT_AVOIDS_OTHERS = True


def shift_to_contain(
    polygon: np.ndarray, seen: np.ndarray, avoid: BaseGeometry | None = None
) -> np.ndarray:
    """``polygon`` (V, 2) translated the least so that its bounding box contains the bounding
    box of ``seen`` on each axis where it is wide enough (centred on ``seen`` where it is not).

    A partly seen room is a real room cut by the edge of what was seen, so its completed shape
    should contain the seen part; shifting a decoded rectangle onto it keeps it a rectangle,
    where a union with a misplaced one would grow an L-shape. With ``avoid`` (the other rooms
    of the input, a shapely geometry) the room goes, of the shifts that contain the seen part,
    to the one that overlaps them least, each metre further from the least shift costing
    :data:`SHIFT_COST` m^2: the room continues beyond the edge of the view, not into the rooms
    seen beside it.
    """
    p = np.asarray(polygon, dtype=np.float64)
    s = np.asarray(seen, dtype=np.float64)
    p_lo, p_hi = p.min(axis=0), p.max(axis=0)  # (2,) each
    s_lo, s_hi = s.min(axis=0), s.max(axis=0)
    fits = (p_hi - p_lo) >= (s_hi - s_lo)  # (2,) per axis
    shift = np.where(
        fits,
        np.maximum(s_hi - p_hi, 0.0) + np.minimum(s_lo - p_lo, 0.0),
        0.5 * (s_lo + s_hi) - 0.5 * (p_lo + p_hi),
    )
    if not SHIFT_AVOIDS_OTHERS or avoid is None or avoid.is_empty or not fits.any():
        return p + shift[None, :]
    geom = to_shapely(p).buffer(0)
    if shapely_translate(geom, *shift).intersection(avoid).area <= 1e-6:
        return p + shift[None, :]
    # The overlap changes slope only where a wall of the room meets a wall of the other
    # rooms, so the shifts tried are those, the two ends and the least shift, per axis.
    corners = shapely.get_coordinates(avoid)  # (K, 2) the other rooms' vertices
    axes = []
    for a in (0, 1):
        if not fits[a]:
            axes.append(np.array([shift[a]]))
            continue
        lo, hi = s_hi[a] - p_hi[a], s_lo[a] - p_lo[a]
        edges = np.unique(corners[:, a])  # (K',) wall lines of the other rooms
        tries = np.concatenate([[lo, hi, shift[a]], edges - p_lo[a], edges - p_hi[a]])
        axes.append(np.unique(tries[(tries >= lo - 1e-9) & (tries <= hi + 1e-9)]))
    dx, dy = (g.ravel() for g in np.meshgrid(*axes, indexing="ij"))  # (S,) each
    moved = [shapely_translate(geom, x, y) for x, y in zip(dx, dy, strict=True)]
    overlap = shapely.area(shapely.intersection(np.asarray(moved, dtype=object), avoid))  # (S,)
    cost = overlap + SHIFT_COST * (np.abs(dx - shift[0]) + np.abs(dy - shift[1]))
    best = int(np.argmin(cost))
    return p + np.array([dx[best], dy[best]])[None, :]


#: Metres: a wall of a decoded partial room this close to a wall line of its seen part is moved
#: onto that line (:func:`fit_to_seen`); 0 turns the snapping off. On the 500 masked validation
#: inputs (sampling seed 0) FID 13.8 without the fit, 10.5 / 9.1 / 9.4 / 10.5 with 0.3 / 0.5 /
#: 0.8 / 1.2 m, partial-room IoU 0.517 without, 0.522 / 0.517 / 0.491 / 0.446 (docs/results.md).
SEEN_SNAP = 0.5


def _is_rectilinear(p: np.ndarray) -> bool:
    d = np.abs(following(p) - p)  # (V, 2) edge vectors
    return bool(np.all(np.minimum(d[:, 0], d[:, 1]) <= 1e-9))


def fit_to_seen(
    polygon: np.ndarray,
    seen: np.ndarray,
    snap: float | None = None,
    avoid: BaseGeometry | None = None,
) -> np.ndarray:
    """``polygon`` (V, 2) fitted onto the seen part of its room, before their union.

    A partly seen room holds its seen part, and the walls of the seen part are the room's
    walls except where the view cut it. So ``polygon`` is shifted onto the seen part
    (:func:`shift_to_contain`), and when both outlines are rectilinear (Manhattan rooms) it is
    also stretched, along an axis where it is narrower than the seen part, to the seen part's
    extent, and each of its walls within ``snap`` metres (default :data:`SEEN_SNAP`) of a wall
    line of the seen part is moved onto that line. The union with the seen part then adds no
    steps of a few decimetres to the room's outline. Other outlines (real scans, whose seen
    part is a free-space blob) are only shifted; so is a fitted outline that is not one simple
    polygon.
    """
    snap = SEEN_SNAP if snap is None else float(snap)
    p = shift_to_contain(polygon, seen, avoid)
    s = np.asarray(seen, dtype=np.float64)
    if not (_is_rectilinear(s) and _is_rectilinear(p)):
        return p
    p_lo, p_hi = p.min(axis=0), p.max(axis=0)  # (2,) each
    s_lo, s_hi = s.min(axis=0), s.max(axis=0)
    narrow = (p_hi - p_lo) < (s_hi - s_lo)  # (2,) shift_to_contain centred these axes
    scale = np.where(narrow, (s_hi - s_lo) / np.maximum(p_hi - p_lo, 1e-9), 1.0)
    centre = 0.5 * (p_lo + p_hi)
    stretched = centre + (p - centre) * scale[None, :]
    tries = [stretched]
    if snap > 0:
        snapped = stretched.copy()
        for axis in (0, 1):
            lines = np.unique(s[:, axis])  # the seen part's wall lines along this axis
            gap = np.abs(snapped[:, axis, None] - lines[None, :])  # (V, L)
            nearest = gap.argmin(axis=1)
            close = gap[np.arange(len(snapped)), nearest] <= snap
            snapped[close, axis] = lines[nearest[close]]
        tries.insert(0, snapped)
    for cand in tries:
        ring = _simple_ring(cand)
        if ring is not None:
            return ring
    return p


def _simple_ring(points: np.ndarray) -> np.ndarray | None:
    """``points`` as a clean polygon when, with repeated and collinear vertices dropped, they
    bound one simple polygon of positive area; else None."""
    ring = drop_collinear(np.asarray(points, dtype=np.float64))
    if len(ring) < 3 or not to_shapely(ring).is_valid:
        return None
    return clean_polygon(ring)


def covering_union(
    polygon: np.ndarray | None, seen: np.ndarray, avoid: BaseGeometry | None = None
) -> np.ndarray:
    """A single polygon that contains ``seen``: the union of ``polygon`` with it.

    ``polygon`` is first fitted onto the seen part (:func:`fit_to_seen`); when the union
    still falls apart, it is moved so that its centroid sits on the seen part's; when that
    fails too, or ``polygon`` is None, the seen polygon itself is returned (cleaned). The result
    is a (V, 2) CCW array.
    """
    seen_arr = np.asarray(seen, dtype=np.float64)
    seen_geom = to_shapely(seen_arr).buffer(0)
    fallback = clean_polygon(seen_arr)
    fallback = seen_arr if fallback is None else fallback
    if polygon is None:
        return fallback
    geom = to_shapely(fit_to_seen(polygon, seen_arr, avoid=avoid)).buffer(0)
    candidates = [geom]
    if not geom.is_empty and geom.area > 0:
        c, sc = geom.centroid, seen_geom.centroid
        candidates.append(shapely_translate(geom, sc.x - c.x, sc.y - c.y))
    for cand in candidates:
        union = cand.union(seen_geom)
        if union.geom_type != "Polygon":
            continue
        ring = clean_polygon(union)
        if ring is None:
            continue
        covered = to_shapely(ring).buffer(1e-9).intersection(seen_geom).area
        if covered >= (1.0 - 1e-6) * seen_geom.area:
            return ring
    return fallback


class UnionOperator:
    """rho(., . | E, D): decode partial rooms' boundaries, union with the seen polygon, re-encode.

    ``observed[b][i]`` is the seen polygon (V, 2) of partial room slot i of sample b, in the
    scene's centred metric frame. ``to_polygon(points)`` turns a decoded point cloud (P, 2) into
    a polygon or None (the post-processing). Rooms whose decoded shape fails keep the seen
    polygon itself as their shape. ``avoid[b][i]`` (optional): the other input rooms of that
    slot, same frame, which its fit onto the seen part keeps out of (:func:`shift_to_contain`).
    """

    def __init__(
        self,
        codec: ShapeCodecLike,
        observed: list[dict[int, np.ndarray]],
        to_polygon: Callable[[np.ndarray], np.ndarray | None],
        avoid: list[dict[int, BaseGeometry]] | None = None,
    ) -> None:
        self.codec = codec
        self.observed = observed
        self.to_polygon = to_polygon
        self.avoid = avoid if avoid is not None else [{} for _ in observed]

    def __call__(self, geometry: Tensor, partial_rooms: Tensor) -> Tensor:
        out = geometry.clone()  # (B, N, G)
        items = [(b, i) for b, seen in enumerate(self.observed) for i in seen]
        if not items:
            return out
        codes = torch.stack([geometry[b, i, 2:] for b, i in items])  # (M, D)
        centres = torch.stack([geometry[b, i, :2] for b, i in items]) * CENTRE_SCALE  # (M, 2)
        points = self.codec.decode(codes.float()).detach().cpu().numpy()  # (M, P, 2)
        unions = []
        for k, (b, i) in enumerate(items):
            pts = points[k] + centres[k].cpu().numpy()[None, :]  # (P, 2), scene frame
            poly = self.to_polygon(pts)
            seen = self.observed[b][i]
            unions.append(covering_union(poly, seen, self.avoid[b].get(i)))
        new_codes, new_centres = self.codec.encode_polygons(unions)  # (M, D), (M, 2)
        new_codes = torch.as_tensor(new_codes, dtype=out.dtype, device=out.device)
        new_centres = torch.as_tensor(new_centres, dtype=out.dtype, device=out.device)
        for k, (b, i) in enumerate(items):
            out[b, i, :2] = new_centres[k] / CENTRE_SCALE
            out[b, i, 2:] = new_codes[k]
        return out


def known_edge_mask(
    status: list[str], connections: set[frozenset[int]], num_slots: int
) -> tuple[Tensor, Tensor]:
    """Known-edge mask and values (each (P,)) for one scene.

    ``status[i]`` is "observed", "partial" or "free" for slot i; ``connections`` holds the
    observed connections as slot pairs. Pairs of two observed rooms are known (present when
    connected); observed connections with a partial room are known to be present.
    """
    rows, cols = upper_triangle(num_slots)
    known = torch.zeros(len(rows), dtype=torch.bool)
    value = torch.zeros(len(rows), dtype=torch.long)
    for p, (i, j) in enumerate(zip(rows.tolist(), cols.tolist(), strict=True)):
        connected = frozenset((i, j)) in connections
        if status[i] == "observed" and status[j] == "observed":
            known[p] = True
            value[p] = int(connected)
        elif connected:
            known[p] = True
            value[p] = 1
    return known, value


@dataclass
class Prepared:
    """The conditioning of one input scene (slot tensors of its rooms), before it is repeated
    over a batch. ``status`` per slot: ``observed``, ``partial`` or ``free``; ``origin`` (2,):
    the scene frame's offset; ``observed_local``: slot -> seen polygon (scene frame minus
    ``origin``) of each partial room; ``others_local``: slot -> the union of the other input
    rooms (same frame) of each partial room; ``frame``: which frame ``origin`` centres
    (:data:`FRAMES`)."""

    origin: np.ndarray
    status: list[str]
    labels0: Tensor
    known_labels: Tensor
    geometry0: Tensor
    known_edges: Tensor
    edges0: Tensor
    observed_local: dict[int, np.ndarray]
    others_local: dict[int, BaseGeometry] = field(default_factory=dict)
    #: ``seen`` (centred on the seen outlines) or ``reference`` (an origin was given)
    frame: str = "seen"

    def condition(
        self,
        batch: int,
        codec: ShapeCodecLike,
        to_polygon: Callable[[np.ndarray], np.ndarray | None],
        rho_steps: int = DEFAULT_RHO_STEPS,
        pin_partial_centres: bool = True,
    ) -> Condition:
        """The :class:`Condition` of ``batch`` samples of this scene."""

        def rep(x: Tensor) -> Tensor:
            return x[None].expand(batch, *x.shape).clone()

        status = self.status
        known_rooms = torch.tensor([s == "observed" for s in status])
        partial_rooms = torch.tensor([s == "partial" for s in status])
        rho = None
        if self.observed_local:
            rho = UnionOperator(
                codec,
                [dict(self.observed_local) for _ in range(batch)],
                to_polygon,
                [dict(self.others_local) for _ in range(batch)],
            )
        return Condition(
            known_rooms=rep(known_rooms),
            partial_rooms=rep(partial_rooms),
            known_labels=rep(self.known_labels),
            labels0=rep(self.labels0),
            geometry0=rep(self.geometry0),
            known_edges=rep(self.known_edges),
            edges0=rep(self.edges0),
            rho=rho,
            rho_steps=rho_steps,
            pin_partial_centres=pin_partial_centres,
        )


def prepare_condition(
    scene: SceneGraph,
    codec: ShapeCodecLike,
    max_rooms: int,
    geometry_dim: int,
    origin: np.ndarray | None = None,
) -> Prepared:
    """The slot tensors of ``scene``'s rooms (observed: full outline; partial: the seen part)
    and connections, for a model of ``max_rooms`` slots of ``geometry_dim`` channels, in the
    frame centred on ``origin`` (2,) (metres, the scene's coordinates; default the
    bounding-box centre of the seen outlines)."""
    rooms = list(scene.rooms)
    seen = [np.asarray(r.polygon, dtype=np.float64) for r in rooms]
    given = origin
    origin = scene_origin(seen) if given is None else np.asarray(given, dtype=np.float64)
    N = max_rooms
    status = ["free"] * N
    labels0 = torch.full((N,), EMPTY_LABEL, dtype=torch.long)
    known_labels = torch.zeros(N, dtype=torch.bool)
    geometry0 = torch.zeros(N, geometry_dim)
    local = [p - origin[None, :] for p in seen]
    if rooms:
        codes, centres = codec.encode_polygons(local)
        codes = torch.as_tensor(codes, dtype=torch.float32)
        centres = torch.as_tensor(centres, dtype=torch.float32)
        geometry0[: len(rooms), :2] = centres / CENTRE_SCALE
        geometry0[: len(rooms), 2:] = codes
    for i, r in enumerate(rooms):
        status[i] = "partial" if r.status == "partial" else "observed"
        idx = label_index(r.label)
        if idx != UNKNOWN_LABEL:
            labels0[i] = idx
            known_labels[i] = True
    index = {r.id: i for i, r in enumerate(rooms)}
    pairs = {
        frozenset((index[c.source], index[c.target]))
        for c in scene.connections
        if c.source in index and c.target in index and c.source != c.target
    }
    known_edges, edges0 = known_edge_mask(status, pairs, N)
    return Prepared(
        origin=origin,
        status=status,
        labels0=labels0,
        known_labels=known_labels,
        geometry0=geometry0,
        known_edges=known_edges,
        edges0=edges0,
        observed_local={i: local[i] for i in range(len(rooms)) if status[i] == "partial"},
        others_local={
            i: shapely.union_all([to_shapely(q).buffer(0) for j, q in enumerate(local) if j != i])
            for i in range(len(rooms))
            if status[i] == "partial" and len(rooms) > 1
        },
        frame="seen" if given is None else "reference",
    )
