"""Scene graph <-> room slots: the tensors the room-layer diffusion works on.

A scene's room layer becomes ``N = max_rooms`` (22) slots. Slot ``i`` holds

* a label ``z_i`` in ``0 .. 17``: the 17 room categories of :data:`sgpredict.vocab.ROOM_LABELS`
  and :data:`EMPTY_LABEL` (17) for padding slots; :data:`UNKNOWN_LABEL` (-1) marks a room whose
  category the input leaves null (only in conditioning inputs, never in training data);
* a geometric feature ``x_i = (t_i, s_i)``: the floor-plan centre ``t_i`` and the latent shape
  code ``s_i`` in [-1, 1]^D of the room's boundary from the shape autoencoder. The paper's
  ``t_i`` is 3-D (with floor height); every dataset sgpredict trains on is single-storey, so
  here ``t_i`` is the 2-D centre (x, y) only;
* upper-triangle traversability edges ``e_ij`` in {0, 1}, stored as a symmetric (N, N) matrix
  with a zero diagonal.

Frame: a scene is centred on the bounding-box centre of all its rooms (for a completion input,
of the rooms it has), kept at metric scale and divided by :data:`CENTRE_SCALE` (6 m) so that
centres of scenes up to about 12 m across lie in [-1, 1]. The shape code is computed by the
autoencoder in the room's own frame (its centre subtracted, metres), so it does not depend on
where the room lies. Padding slots have the empty label, zero centre and zero code (as in the
paper) and no edges.

Rotation augmentation: a scene rotated by ``k`` x 90 degrees about its centre has its room
centres rotated and its rooms' codes re-encoded from the rotated polygons. :func:`encode_scene`
pre-computes all requested rotations at once, so training never calls the encoder again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import torch
from torch import Tensor

from ..schema import Connection, Room, SceneGraph
from ..vocab import NUM_ROOM_LABELS, ROOM_INDEX, ROOM_LABELS

#: N, the number of room slots (the paper's maximum over 3D-FRONT).
MAX_ROOMS = 22
#: Number of label classes seen by the networks: 17 categories + empty.
NUM_LABEL_CLASSES = NUM_ROOM_LABELS + 1
#: The label index of an empty (padding) slot.
EMPTY_LABEL = NUM_ROOM_LABELS
#: Marks a room whose label is unknown (null) in a conditioning input.
UNKNOWN_LABEL = -1
#: Metres per unit of the normalised centre coordinates.
CENTRE_SCALE = 6.0


class ShapeCodecLike(Protocol):
    """What the room layer needs from the shape autoencoder (``sgpredict.models`` ShapeCodec)."""

    latent_dim: int

    def encode_polygons(self, polygons: list[np.ndarray]) -> tuple[Tensor, Tensor]:
        """Codes (M, D) in [-1, 1] and centres (M, 2) in metres of M room polygons."""
        ...

    def decode(self, codes: Tensor) -> Tensor:
        """Boundary points (M, P, 2) in metres, relative to the room centre, of M codes."""
        ...


def rotate90(points: np.ndarray, k: int) -> np.ndarray:
    """``points`` (..., 2) rotated counter-clockwise by ``k`` x 90 degrees about the origin."""
    k %= 4
    x, y = points[..., 0], points[..., 1]
    if k == 0:
        out = np.stack([x, y], axis=-1)
    elif k == 1:
        out = np.stack([-y, x], axis=-1)
    elif k == 2:
        out = np.stack([-x, -y], axis=-1)
    else:
        out = np.stack([y, -x], axis=-1)
    return out.astype(np.float64)


def scene_origin(polygons: list[np.ndarray]) -> np.ndarray:
    """The bounding-box centre (2,) of all ``polygons`` (metres); zeros when there are none."""
    if not polygons:
        return np.zeros(2)
    pts = np.concatenate([np.asarray(p, dtype=np.float64) for p in polygons])  # (V, 2)
    return 0.5 * (pts.min(axis=0) + pts.max(axis=0))


def label_index(label: str | None) -> int:
    """The class index of a room label (:data:`UNKNOWN_LABEL` for None)."""
    return UNKNOWN_LABEL if label is None else ROOM_INDEX[label]


def label_name(index: int) -> str | None:
    """The room label of a class index (None for the empty class or unknown)."""
    return ROOM_LABELS[index] if 0 <= index < NUM_ROOM_LABELS else None


@dataclass
class EncodedScene:
    """One scene's rooms as unpadded arrays, in the centred normalised frame.

    ``centres`` and ``codes`` have a leading rotation axis R (one entry per pre-computed
    90-degree rotation ``rotations[r]``).
    """

    room_ids: list[str]
    labels: np.ndarray  # (n,) int64, UNKNOWN_LABEL where null
    centres: np.ndarray  # (R, n, 2) float32, normalised by CENTRE_SCALE
    codes: np.ndarray  # (R, n, D) float32
    edges: np.ndarray  # (n, n) uint8, symmetric, zero diagonal
    origin: np.ndarray  # (2,) metres: the scene centre subtracted
    rotations: tuple[int, ...] = (0,)
    extra: dict = field(default_factory=dict)

    @property
    def num_rooms(self) -> int:
        return len(self.room_ids)


def edge_matrix(room_ids: list[str], connections: list[Connection]) -> np.ndarray:
    """Symmetric (n, n) uint8 adjacency of ``connections`` between ``room_ids`` (others dropped)."""
    index = {rid: i for i, rid in enumerate(room_ids)}
    n = len(room_ids)
    adj = np.zeros((n, n), dtype=np.uint8)
    for c in connections:
        i, j = index.get(c.source), index.get(c.target)
        if i is None or j is None or i == j:
            continue
        adj[i, j] = adj[j, i] = 1
    return adj


def encode_rooms(
    rooms: list[Room],
    connections: list[Connection],
    codec: ShapeCodecLike,
    rotations: tuple[int, ...] = (0,),
    origin: np.ndarray | None = None,
) -> EncodedScene:
    """Encode ``rooms`` (their ``polygon``) and their connections to slots.

    ``origin`` defaults to the bounding-box centre of the rooms. Every rotation in
    ``rotations`` (multiples of 90 degrees, 0..3) is encoded.
    """
    polys = [np.asarray(r.polygon, dtype=np.float64) for r in rooms]  # n x (V, 2)
    origin = scene_origin(polys) if origin is None else np.asarray(origin, dtype=np.float64)
    n = len(rooms)
    labels = np.array([label_index(r.label) for r in rooms], dtype=np.int64)  # (n,)
    D = int(codec.latent_dim)
    centres = np.zeros((len(rotations), n, 2), dtype=np.float32)
    codes = np.zeros((len(rotations), n, D), dtype=np.float32)
    if n:
        for r, k in enumerate(rotations):
            rotated = [rotate90(p - origin, k) for p in polys]
            c, t = codec.encode_polygons(rotated)  # (n, D), (n, 2)
            codes[r] = torch.as_tensor(c).detach().cpu().numpy()
            centres[r] = torch.as_tensor(t).detach().cpu().numpy() / CENTRE_SCALE
    return EncodedScene(
        room_ids=[r.id for r in rooms],
        labels=labels,
        centres=centres,
        codes=codes,
        edges=edge_matrix([r.id for r in rooms], connections),
        origin=origin,
        rotations=tuple(rotations),
    )


def encode_scene(
    scene: SceneGraph, codec: ShapeCodecLike, rotations: tuple[int, ...] = (0,)
) -> EncodedScene:
    """Encode all rooms and connections of ``scene`` (see :func:`encode_rooms`)."""
    return encode_rooms(scene.rooms, scene.connections, codec, rotations)


@dataclass
class SlotBatch:
    """A padded batch of room slots (the clean graph G_0 of the diffusion).

    ``occupied`` marks slots that hold a room of the scene; the others are padding (empty
    label, zero geometry, no edges).
    """

    labels: Tensor  # (B, N) int64 in 0..17 (UNKNOWN_LABEL allowed only in conditioning)
    centres: Tensor  # (B, N, 2)
    codes: Tensor  # (B, N, D)
    edges: Tensor  # (B, N, N) int64 {0, 1}, symmetric, zero diagonal
    occupied: Tensor  # (B, N) bool

    @property
    def geometry(self) -> Tensor:
        """x = (t, s): centres and codes side by side, (B, N, 2 + D)."""
        return torch.cat([self.centres, self.codes], dim=-1)

    def to(self, device: torch.device | str) -> SlotBatch:
        return SlotBatch(*(getattr(self, f).to(device) for f in _SLOT_FIELDS))


_SLOT_FIELDS = ("labels", "centres", "codes", "edges", "occupied")


def collate(
    scenes: list[EncodedScene],
    rotation_index: list[int] | None = None,
    max_rooms: int = MAX_ROOMS,
    permutations: list[np.ndarray] | None = None,
) -> SlotBatch:
    """Pad ``scenes`` to ``max_rooms`` slots; scene b uses its rotation ``rotation_index[b]``.

    ``permutations[b]`` (optional, a permutation of 0..max_rooms-1) shuffles the slots of scene b
    (the network is equivariant, so this only changes where the padding sits).
    """
    B, N = len(scenes), max_rooms
    D = scenes[0].codes.shape[-1] if scenes else 0
    labels = torch.full((B, N), EMPTY_LABEL, dtype=torch.long)
    centres = torch.zeros(B, N, 2)
    codes = torch.zeros(B, N, D)
    edges = torch.zeros(B, N, N, dtype=torch.long)
    occupied = torch.zeros(B, N, dtype=torch.bool)
    for b, sc in enumerate(scenes):
        n = sc.num_rooms
        if n > N:
            raise ValueError(f"scene has {n} rooms, more than the {N} slots")
        r = 0 if rotation_index is None else rotation_index[b]
        labels[b, :n] = torch.as_tensor(sc.labels)
        centres[b, :n] = torch.as_tensor(sc.centres[r])
        codes[b, :n] = torch.as_tensor(sc.codes[r])
        edges[b, :n, :n] = torch.as_tensor(sc.edges.astype(np.int64))
        occupied[b, :n] = True
        if permutations is not None:
            p = torch.as_tensor(permutations[b])
            labels[b], centres[b], codes[b] = labels[b, p], centres[b, p], codes[b, p]
            edges[b] = edges[b][p][:, p]
            occupied[b] = occupied[b, p]
    return SlotBatch(labels, centres, codes, edges, occupied)


def upper_triangle(n: int, device: torch.device | str = "cpu") -> tuple[Tensor, Tensor]:
    """Row and column indices (each (n(n-1)/2,)) of the strict upper triangle of an n x n matrix."""
    iu = torch.triu_indices(n, n, offset=1, device=device)
    return iu[0], iu[1]


def symmetric_from_upper(values: Tensor, n: int) -> Tensor:
    """(B, n(n-1)/2, ...) upper-triangle entries -> (B, n, n, ...) symmetric, zero diagonal."""
    rows, cols = upper_triangle(n, values.device)
    out = values.new_zeros(values.shape[0], n, n, *values.shape[2:])
    out[:, rows, cols] = values
    out[:, cols, rows] = values
    return out


class NormalisedCodec:
    """A shape codec whose codes are standardised for diffusion: ``(code - mean) / scale``.

    The shape autoencoder's codes use a small part of [-1, 1] (per-dimension standard deviation
    about 0.04-0.12), so under unit-variance Gaussian noise their signal is gone long before the
    centres' is and shapes are only decided in the last few reverse steps. Latent diffusion
    models standardise their latents for this reason; the paper does not say whether it does.
    ``mean`` (D,) is the per-dimension mean of the training codes and ``scale`` a single number
    (twice their overall standard deviation), so normalised codes lie mostly in [-1, 1] and
    :data:`sgpredict.rooms.model.GEOMETRY_CLIP` (1.5) sits at about 3 standard deviations.
    Every other attribute (``latent_dim``, ``checkpoint``, ...) is the wrapped codec's.
    """

    def __init__(self, codec: ShapeCodecLike, mean: np.ndarray | list, scale: float) -> None:
        self.codec = codec
        self.mean = torch.as_tensor(np.asarray(mean, dtype=np.float32))  # (D,)
        self.scale = float(scale)
        if self.mean.shape != (int(codec.latent_dim),) or not self.scale > 0:
            raise ValueError("code statistics do not match the shape autoencoder")

    def __getattr__(self, name: str):
        return getattr(self.codec, name)

    def normalise(self, codes: Tensor) -> Tensor:
        """Raw codes (..., D) -> normalised codes (..., D)."""
        return (codes - self.mean.to(codes.device, codes.dtype)) / self.scale

    def denormalise(self, codes: Tensor) -> Tensor:
        """Normalised codes (..., D) -> raw codes (..., D)."""
        return codes * self.scale + self.mean.to(codes.device, codes.dtype)

    def encode_polygons(self, polygons: list[np.ndarray], **kwargs) -> tuple[Tensor, Tensor]:
        codes, centres = self.codec.encode_polygons(polygons, **kwargs)
        return self.normalise(torch.as_tensor(codes, dtype=torch.float32)), centres

    def decode(self, codes: Tensor) -> Tensor:
        return self.codec.decode(self.denormalise(torch.as_tensor(codes, dtype=torch.float32)))


def code_statistics(codes: np.ndarray) -> tuple[np.ndarray, float]:
    """Per-dimension mean (D,) and the single scale (2 x overall std) of raw codes (..., D)."""
    flat = np.asarray(codes, dtype=np.float64).reshape(-1, codes.shape[-1])  # (M, D)
    mean = flat.mean(axis=0)
    scale = 2.0 * float(np.sqrt(((flat - mean) ** 2).mean()))
    return mean.astype(np.float32), max(scale, 1e-6)
