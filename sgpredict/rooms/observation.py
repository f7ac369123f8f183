"""What the conditional room denoiser is told about a partial scene: the observation tensors.

The conditional denoiser (``RoomDiffusion(..., observation=True)``) gets, beside the noisy
graph G_t, a clean description of what is known, per slot and per slot pair. Training
(:mod:`sgpredict.rooms.data`, masks drawn on the fly) and completion (a partial
:class:`~sgpredict.schema.SceneGraph`, :func:`observe_scene`) both build it with
:func:`slot_features`, so the two cannot drift apart.

Per slot (``F = node_features(D)`` channels, D the shape-code size):

=========  ======  ==========================================================================
channels   width   meaning
=========  ======  ==========================================================================
flag       4       one-hot: FREE (a slot that may hold a new room or stay empty), OBSERVED
                   (fully seen room), PARTIAL (room seen in part), UNSEEN (a room the input
                   knows exists, e.g. behind a seen door, with no seen outline)
seen box   4       centre (2) and half-extent (2) of the bounding box of the seen outline
                   (observed: the room; partial: its seen part), metres / CENTRE_SCALE, in
                   the scene frame; zero for FREE and UNSEEN
geometry   2 + D   the clean diffusion geometry (centre and shape code) of OBSERVED rooms;
                   zero otherwise
label      18      one-hot over the 17 room categories, or the "unknown" token (channel 17)
                   for a room whose category is not given; zero for FREE slots
objects    33      normalised counts over the object vocabulary (31) of the room's observed
                   objects, a flag "objects known" and log(1 + count) / log(16)
=========  ======  ==========================================================================

A model built with reference inputs (layout version 2, ours) also reads, per slot, the
**retrieved layout** of the input: the training layout that best fits its observed rooms
(:meth:`sgpredict.baselines.retrieval.RetrievalCompleter.reference_layout`), one retrieved
room per slot:

=========  ======  ==========================================================================
reference  22      a flag (the slot holds a retrieved room), its bounding box's centre (2) and
                   half-extent (2) in the frame as for the seen box, and its category
                   one-hot (17). A retrieved room matched to an input room sits in that
                   room's slot (for a partial room: the retrieval's guess of the whole room);
                   the others in free slots. Zero where nothing was retrieved.
=========  ======  ==========================================================================

Per slot pair (upper triangle, P = N(N-1)/2): one-hot over unknown / known connected / known
not connected. Known pairs follow the zero-shot conditioning's rule: a pair of two observed
rooms is known either way; an observed connection with a partial or unseen room is known to
be present; every other pair is unknown.

An all-zero observation (no flag set, no edge state) means "nothing is known": it is what
condition-dropped training examples see, what :meth:`Observation.null_like` gives for
classifier-free guidance, and what generation passes. Because the conditional inputs enter
the network through zero-initialised projections, a freshly fine-tuned model with an all-zero
observation equals the unconditional model it started from.

Frame: a completion is centred on the bounding-box centre of its seen outlines
(:func:`observation_origin`), at test time and in training alike.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
import torch
from torch import Tensor

from ..schema import SceneGraph
from ..vocab import NUM_OBJECT_LABELS, NUM_ROOM_LABELS, OBJECT_INDEX
from .encoding import CENTRE_SCALE, UNKNOWN_LABEL, label_index, rotate90, upper_triangle

if TYPE_CHECKING:
    from shapely.geometry.base import BaseGeometry

#: Slot flags.
FREE, OBSERVED, PARTIAL, UNSEEN = 0, 1, 2, 3
NUM_FLAGS = 4
#: Edge states of a slot pair.
EDGE_UNKNOWN, EDGE_PRESENT, EDGE_ABSENT = 0, 1, 2
EDGE_FEATURES = 3
#: Label channels: 17 categories + the unknown token.
LABEL_FEATURES = NUM_ROOM_LABELS + 1
UNKNOWN_TOKEN = NUM_ROOM_LABELS
#: Object channels: the normalised bag, "objects known", log-count.
OBJECT_FEATURES = NUM_OBJECT_LABELS + 2
#: log(1 + count) is divided by this (16 objects -> 1).
LOG_COUNT_SCALE = float(np.log(17.0))
#: Reference channels: flag, box centre and half-extent, category one-hot.
REFERENCE_FEATURES = 1 + 4 + NUM_ROOM_LABELS
#: Version of the feature layout (stored in checkpoints): 1 without, 2 with reference inputs.
LAYOUT_VERSION = 1
REFERENCE_LAYOUT_VERSION = 2


def node_features(latent_dim: int, reference: bool = False) -> int:
    """F, the number of per-slot observation channels for shape codes of size ``latent_dim``
    (``reference``: with the retrieved-layout channels at the end)."""
    base = NUM_FLAGS + 4 + 2 + int(latent_dim) + LABEL_FEATURES + OBJECT_FEATURES
    return base + (REFERENCE_FEATURES if reference else 0)


def layout(latent_dim: int, reference: bool = False) -> dict:
    """The feature layout (stored with a conditional checkpoint): names and widths."""
    nodes = [
        ["flag", NUM_FLAGS],
        ["seen_box", 4],
        ["geometry", 2 + int(latent_dim)],
        ["label", LABEL_FEATURES],
        ["objects", OBJECT_FEATURES],
    ]
    if reference:
        nodes.append(["reference", REFERENCE_FEATURES])
    return {
        "version": REFERENCE_LAYOUT_VERSION if reference else LAYOUT_VERSION,
        "node_features": node_features(latent_dim, reference),
        "edge_features": EDGE_FEATURES,
        "node_layout": nodes,
        "edge_layout": ["unknown", "present", "absent"],
    }


def reference_warm_start(weight: Tensor, latent_dim: int) -> Tensor:
    """First-layer weights (H, REFERENCE_FEATURES) for the reference channels of a model
    fine-tuned from one without them, whose first observation layer is ``weight`` (H, F): a
    retrieved room's box and category read as a seen room's box and given label are (the
    ``seen_box`` and ``label`` columns copied), its flag starts at zero. The network then
    starts out placing a room where the retrieved layout has one and learns from there how far
    to trust it (with zero columns it would have to discover the channels from nothing)."""
    box = slice(NUM_FLAGS, NUM_FLAGS + 4)
    label0 = NUM_FLAGS + 4 + 2 + int(latent_dim)
    flag = torch.zeros_like(weight[:, :1])
    return torch.cat([flag, weight[:, box], weight[:, label0 : label0 + NUM_ROOM_LABELS]], dim=1)


def layout_has_reference(stored: dict) -> bool:
    """Whether a stored feature layout (:func:`layout`) has the reference channels."""
    return any(name == "reference" for name, _ in stored.get("node_layout", []))


class ReferenceLayout(Protocol):
    """A retrieved layout of a partial scene (what
    :meth:`sgpredict.baselines.retrieval.RetrievalCompleter.reference_layout` returns): its
    ``rooms`` as (label, polygon (V, 2)) in the scene's coordinates, ``matches`` (the id of
    an input room -> the index of the retrieved room matched to it) and the ``footprint`` of
    those rooms with the input's (a shapely geometry)."""

    @property
    def rooms(self) -> Sequence[tuple[str, np.ndarray]]: ...

    @property
    def matches(self) -> Mapping[str, int]: ...

    @property
    def footprint(self) -> BaseGeometry: ...


@dataclass
class SlotReference:
    """Retrieved rooms of one scene for :func:`slot_features`: ``boxes`` (R, 4) bounding
    boxes (metres, the scene's coordinates), ``labels`` (R,) category indices and ``slots``
    (R,) the slot each sits in."""

    boxes: np.ndarray
    labels: np.ndarray
    slots: np.ndarray


@dataclass
class Observation:
    """Observation tensors of a batch: ``nodes`` (B, N, F) and ``edges`` (B, P, 3)."""

    nodes: Tensor
    edges: Tensor

    @property
    def batch_size(self) -> int:
        return int(self.nodes.shape[0])

    def null_like(self) -> Observation:
        """The all-zero ("nothing known") observation of the same shape."""
        return Observation(torch.zeros_like(self.nodes), torch.zeros_like(self.edges))

    def repeat(self, batch: int) -> Observation:
        """A batch of ``batch`` copies of a one-scene observation (B = 1)."""
        if self.batch_size != 1:
            raise ValueError("repeat() needs a one-scene observation")
        return Observation(
            self.nodes.expand(batch, *self.nodes.shape[1:]).clone(),
            self.edges.expand(batch, *self.edges.shape[1:]).clone(),
        )

    def repeat_each(self, times: int) -> Observation:
        """Each scene's row ``times`` times in a row (B * times rows, scene b's at b * times..)."""
        return Observation(
            self.nodes.repeat_interleave(times, dim=0), self.edges.repeat_interleave(times, dim=0)
        )

    def to(self, device: torch.device | str) -> Observation:
        return Observation(self.nodes.to(device), self.edges.to(device))

    @staticmethod
    def concat(observations: list[Observation]) -> Observation:
        """One batch from several, in order."""
        return Observation(
            torch.cat([o.nodes for o in observations]), torch.cat([o.edges for o in observations])
        )

    @staticmethod
    def null(batch: int, max_rooms: int, latent_dim: int, reference: bool = False) -> Observation:
        """All-zero observations of ``batch`` scenes (generation)."""
        P = max_rooms * (max_rooms - 1) // 2
        return Observation(
            torch.zeros(batch, max_rooms, node_features(latent_dim, reference)),
            torch.zeros(batch, P, EDGE_FEATURES),
        )


# ---------------------------------------------------------------------- shared building blocks
def polygon_box(polygon) -> np.ndarray:
    """The bounding box (4,) = (x0, y0, x1, y1) of a polygon (V, 2), metres."""
    pts = np.asarray(polygon, dtype=np.float64)
    return np.concatenate([pts.min(axis=0), pts.max(axis=0)])


def observation_origin(boxes: np.ndarray, flags: np.ndarray) -> np.ndarray | None:
    """The frame centre (2,) of an observation: the bounding-box centre of the seen outlines
    (``boxes`` (n, 4) of the rooms whose ``flags`` are OBSERVED or PARTIAL); None if none."""
    seen = (flags == OBSERVED) | (flags == PARTIAL)
    if not seen.any():
        return None
    b = np.asarray(boxes, dtype=np.float64)[seen]
    lo, hi = b[:, :2].min(axis=0), b[:, 2:].max(axis=0)
    return 0.5 * (lo + hi)


def object_bags(room_ids: list[str], objects: list[tuple[str, str]]) -> np.ndarray:
    """Counts (n, 31) of ``objects`` = [(room id, object label)] per room of ``room_ids``."""
    index = {rid: i for i, rid in enumerate(room_ids)}
    bags = np.zeros((len(room_ids), NUM_OBJECT_LABELS), dtype=np.float32)
    for rid, label in objects:
        i = index.get(rid)
        if i is not None and label in OBJECT_INDEX:
            bags[i, OBJECT_INDEX[label]] += 1.0
    return bags


def edge_states(flags: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
    """Edge states (n, n) int64 of the rooms with ``flags`` (n,) and observed ``adjacency``
    (n, n) {0, 1}: two OBSERVED rooms -> present / absent; a connection where both ends are
    OBSERVED, PARTIAL or UNSEEN -> present; everything else unknown."""
    f = np.asarray(flags)
    adj = np.asarray(adjacency).astype(bool)
    obs = f == OBSERVED
    seen = f != FREE
    out = np.full(adj.shape, EDGE_UNKNOWN, dtype=np.int64)
    both_obs = obs[:, None] & obs[None, :]
    out[both_obs] = EDGE_ABSENT
    out[adj & seen[:, None] & seen[None, :]] = EDGE_PRESENT
    np.fill_diagonal(out, EDGE_UNKNOWN)
    return out


def _frame_boxes(
    boxes: np.ndarray, origin: np.ndarray, rotation: int
) -> tuple[np.ndarray, np.ndarray]:
    """Centres and half-extents (m, 2) each, / CENTRE_SCALE, of boxes (m, 4) in the scene's
    coordinates, in the frame centred on ``origin`` and turned ``rotation`` times 90 degrees
    (the two corners rotated, then re-sorted)."""
    b = np.asarray(boxes, dtype=np.float64)
    lo = rotate90(b[:, :2] - origin[None, :], rotation)
    hi = rotate90(b[:, 2:] - origin[None, :], rotation)
    return 0.5 * (lo + hi) / CENTRE_SCALE, 0.5 * np.abs(hi - lo) / CENTRE_SCALE


def slot_features(
    flags: np.ndarray,
    labels: np.ndarray,
    boxes: np.ndarray,
    geometry: np.ndarray,
    bags: np.ndarray,
    objects_known: np.ndarray,
    edges: np.ndarray,
    origin: np.ndarray,
    rotation: int = 0,
    max_rooms: int = 22,
    slots: np.ndarray | None = None,
    reference: SlotReference | None = None,
    with_reference: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Observation tensors of one scene: nodes (N, F) and edges (P, 3), float32.

    Inputs per room r of the n rooms (n <= N): ``flags`` (n,) (FREE rooms are rooms of the
    truth that the observation does not contain: they look like free slots), ``labels`` (n,)
    class indices (UNKNOWN_LABEL: not given), ``boxes`` (n, 4) seen bounding boxes in metres in
    the scene's own coordinates (ignored for FREE / UNSEEN), ``geometry`` (n, 2 + D) the clean
    diffusion geometry in the final frame (used for OBSERVED rooms only), ``bags`` (n, 31)
    observed object counts, ``objects_known`` (n,) bool, ``edges`` (n, n) edge states
    (:func:`edge_states`). ``origin`` (2,) is the frame centre in the scene's coordinates and
    ``rotation`` the number of 90-degree turns applied after centring (training
    augmentation). Room r sits in slot ``slots[r]`` (default r); slots no room occupies are
    FREE. ``with_reference``: the layout with the reference channels (version 2), filled from
    ``reference`` (zero without one).
    """
    f = np.asarray(flags, dtype=np.int64)
    n = len(f)
    N = int(max_rooms)
    G = np.asarray(geometry).shape[-1]
    D = G - 2
    F = node_features(D, with_reference or reference is not None)
    slot = np.arange(n) if slots is None else np.asarray(slots, dtype=np.int64)
    nodes = np.zeros((N, F), dtype=np.float32)
    # flags: every slot gets one (FREE where no room of the observation sits)
    flag_of_slot = np.full(N, FREE, dtype=np.int64)
    flag_of_slot[slot] = f
    nodes[np.arange(N), flag_of_slot] = 1.0
    col = NUM_FLAGS
    # seen boxes: rotate the two corners about the origin, re-sort, centre and half-extent
    seen = (f == OBSERVED) | (f == PARTIAL)
    if seen.any():
        c, h = _frame_boxes(np.asarray(boxes)[seen], origin, rotation)  # (m, 2) each
        nodes[slot[seen], col : col + 2] = c
        nodes[slot[seen], col + 2 : col + 4] = h
    col += 4
    obs = f == OBSERVED
    if obs.any():
        nodes[slot[obs], col : col + G] = np.asarray(geometry, dtype=np.float32)[obs]
    col += G
    # labels of the rooms the observation holds (OBSERVED / PARTIAL / UNSEEN)
    held = f != FREE
    lab = np.asarray(labels, dtype=np.int64)
    lab_col = np.where(lab == UNKNOWN_LABEL, UNKNOWN_TOKEN, lab)
    nodes[slot[held], col + lab_col[held]] = 1.0
    col += LABEL_FEATURES
    known = np.asarray(objects_known, dtype=bool) & held
    if known.any():
        counts = np.asarray(bags, dtype=np.float32)[known]  # (m, 31)
        total = counts.sum(axis=1, keepdims=True)  # (m, 1)
        nodes[slot[known], col : col + NUM_OBJECT_LABELS] = counts / np.maximum(total, 1.0)
        nodes[slot[known], col + NUM_OBJECT_LABELS] = 1.0
        nodes[slot[known], col + NUM_OBJECT_LABELS + 1] = np.log1p(total[:, 0]) / LOG_COUNT_SCALE
    col += OBJECT_FEATURES
    if reference is not None and len(reference.slots):
        rs = np.asarray(reference.slots, dtype=np.int64)
        c, h = _frame_boxes(reference.boxes, origin, rotation)  # (R, 2) each
        nodes[rs, col] = 1.0
        nodes[rs, col + 1 : col + 3] = c
        nodes[rs, col + 3 : col + 5] = h
        nodes[rs, col + 5 + np.asarray(reference.labels, dtype=np.int64)] = 1.0
    # edges: (N, N) states -> upper triangle one-hot (P, 3)
    states = np.full((N, N), EDGE_UNKNOWN, dtype=np.int64)
    states[np.ix_(slot, slot)] = np.asarray(edges, dtype=np.int64)
    rows, cols = np.triu_indices(N, k=1)
    e = np.zeros((len(rows), EDGE_FEATURES), dtype=np.float32)
    e[np.arange(len(rows)), states[rows, cols]] = 1.0
    return nodes, e


# ---------------------------------------------------------------------- test time
_FLAG_OF_STATUS = {"observed": OBSERVED, "partial": PARTIAL, "predicted": OBSERVED}


def scene_origin_of(scene: SceneGraph) -> np.ndarray:
    """The frame centre of a partial scene (bounding-box centre of its rooms' polygons, i.e.
    of the seen outlines; zeros when it has no room). The predictor's frame is the same."""
    if not scene.rooms:
        return np.zeros(2)
    boxes = np.stack([polygon_box(r.polygon) for r in scene.rooms])
    return 0.5 * (boxes[:, :2].min(axis=0) + boxes[:, 2:].max(axis=0))


def observe_scene(
    scene: SceneGraph,
    geometry: Tensor | np.ndarray,
    max_rooms: int,
    origin: np.ndarray | None = None,
    reference: ReferenceLayout | None = None,
    with_reference: bool = False,
) -> Observation:
    """The observation (B = 1) of a partial scene whose rooms sit in slots 0..n-1 in order.

    ``geometry`` (n or N, 2 + D): the rooms' clean diffusion geometry in the completion frame,
    as the conditioning computes it (normalised centre and shape code of each room's polygon;
    rows of partial rooms are ignored). ``origin``: the frame centre in the scene's coordinates
    (default :func:`scene_origin_of`). Rooms are OBSERVED unless their status is "partial";
    labels null in the input are given as unknown; objects are known in every room when the
    scene has any object, unknown everywhere when it has none. ``with_reference``: the layout
    with the reference channels, filled from the retrieved ``reference`` layout
    (:func:`reference_slots`; zero without one).
    """
    rooms = list(scene.rooms)
    n = len(rooms)
    if n > max_rooms:
        raise ValueError(f"scene has {n} rooms, more than the {max_rooms} slots")
    geom = torch.as_tensor(geometry).detach().cpu().float().numpy()[:n]
    if origin is None:
        origin = scene_origin_of(scene)
    flags = np.array([_FLAG_OF_STATUS.get(r.status, OBSERVED) for r in rooms], dtype=np.int64)
    labels = np.array([label_index(r.label) for r in rooms], dtype=np.int64)
    boxes = np.stack([polygon_box(r.polygon) for r in rooms]) if n else np.zeros((0, 4))
    ids = [r.id for r in rooms]
    bags = object_bags(ids, [(o.room, o.label) for o in scene.objects])
    objects_known = np.full(n, bool(scene.objects))
    index = {rid: i for i, rid in enumerate(ids)}
    adj = np.zeros((n, n), dtype=np.int64)
    for c in scene.connections:
        i, j = index.get(c.source), index.get(c.target)
        if i is not None and j is not None and i != j:
            adj[i, j] = adj[j, i] = 1
    nodes, edges = slot_features(
        flags, labels, boxes, geom.reshape(n, -1) if n else np.zeros((0, geom.shape[-1])),
        bags, objects_known, edge_states(flags, adj), np.asarray(origin, dtype=np.float64),
        rotation=0, max_rooms=max_rooms,
        reference=None if reference is None else reference_slots(ids, reference, max_rooms),
        with_reference=with_reference,
    )  # fmt: skip
    return Observation(torch.from_numpy(nodes)[None], torch.from_numpy(edges)[None])


def reference_slots(
    room_ids: list[str], reference: ReferenceLayout, max_rooms: int
) -> SlotReference:
    """The slots of a retrieved layout's rooms for a scene whose rooms (``room_ids``) sit in
    slots 0..n-1: a retrieved room matched to an input room in that room's slot, the others
    in the free slots n, n+1, ... in retrieval order (those beyond the last slot left out)."""
    index = {rid: i for i, rid in enumerate(room_ids)}
    slot_of = {j: index[rid] for rid, j in reference.matches.items() if rid in index}
    free = iter(range(len(room_ids), max_rooms))
    boxes, labels, slots = [], [], []
    for j, (label, polygon) in enumerate(reference.rooms):
        s = slot_of.get(j)
        if s is None:
            s = next(free, None)
        if s is None:
            continue
        boxes.append(polygon_box(polygon))
        labels.append(label_index(label))
        slots.append(s)
    return SlotReference(
        boxes=np.array(boxes, dtype=np.float64).reshape(-1, 4),
        labels=np.array(labels, dtype=np.int64),
        slots=np.array(slots, dtype=np.int64),
    )


def upper_pairs(max_rooms: int) -> tuple[Tensor, Tensor]:
    """The slot pairs (rows, cols) of the P edge rows, the order of :attr:`Observation.edges`."""
    return upper_triangle(max_rooms)
