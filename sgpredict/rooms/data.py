"""Training data of the room model: scenes encoded once, in the four 90-degree rotations.

:func:`encode_dataset` runs the shape encoder over every room of every scene in each rotation
(batched over all rooms, not per scene) and returns one
:class:`~sgpredict.rooms.encoding.EncodedScene` per scene. :func:`load_encoded` adds a cache
file (tensors and lists only, loaded with ``weights_only=True``) keyed by the data file's and
the shape autoencoder's SHA-256, so repeated runs skip the encoding.

:func:`make_collate` is the loop's ``collate``: each item gets a uniformly drawn rotation
(one draw per scene) and a random slot permutation; the batch is a dict of tensors (so the
generic loop can move it to a device), turned back into a
:class:`~sgpredict.rooms.encoding.SlotBatch` by :func:`batch_from_dict`.

The conditional denoiser's examples (:func:`make_conditional_collate`) are drawn from masks
pooled once per scene (:func:`attach_pool`, cached). For a model with reference inputs some
pooled masks also get the layout a :class:`ReferenceSource` retrieves for the partial scene
they leave (:class:`PoolReference`; over the training split, each scene left out of its own
retrievals), and an example drawn with one is told it (:func:`reference_slot_assignment`).
"""

from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from ..errors import InputError
from ..io.files import atomic_write_bytes, sha256_file
from ..io.json import load_scenes
from ..schema import SceneGraph
from ..vocab import NUM_OBJECT_LABELS
from .encoding import (
    CENTRE_SCALE,
    MAX_ROOMS,
    UNKNOWN_LABEL,
    EncodedScene,
    ShapeCodecLike,
    SlotBatch,
    collate,
    edge_matrix,
    label_index,
    rotate90,
    scene_origin,
)
from .observation import (
    FREE,
    OBSERVED,
    PARTIAL,
    UNSEEN,
    Observation,
    ReferenceLayout,
    SlotReference,
    edge_states,
    node_features,
    object_bags,
    observation_origin,
    polygon_box,
    slot_features,
)

ROTATIONS = (0, 1, 2, 3)
CACHE_VERSION = 1


def encode_dataset(
    scenes: list[SceneGraph],
    codec: ShapeCodecLike,
    rotations: tuple[int, ...] = ROTATIONS,
    max_rooms: int = MAX_ROOMS,
    chunk: int = 256,
) -> tuple[list[EncodedScene], dict]:
    """Encode ``scenes`` (skipping those with no room, a null label, or more than
    ``max_rooms`` rooms); returns the encoded scenes and counts of what was skipped."""
    kept: list[SceneGraph] = []
    skipped = {"too_many_rooms": 0, "no_rooms": 0, "unknown_label": 0}
    for sc in scenes:
        problem = _unusable(sc, max_rooms)
        if problem is None:
            kept.append(sc)
        else:
            skipped[problem] += 1
    polys = [[np.asarray(r.polygon, dtype=np.float64) for r in sc.rooms] for sc in kept]
    origins = [scene_origin(p) for p in polys]
    flat_index = [(s, i) for s, p in enumerate(polys) for i in range(len(p))]
    D = int(codec.latent_dim)
    codes = np.zeros((len(rotations), len(flat_index), D), dtype=np.float32)
    centres = np.zeros((len(rotations), len(flat_index), 2), dtype=np.float32)
    with torch.no_grad():
        for r, k in enumerate(rotations):
            rotated = [rotate90(polys[s][i] - origins[s], k) for s, i in flat_index]
            for a in range(0, len(rotated), chunk):
                c, t = codec.encode_polygons(rotated[a : a + chunk])
                codes[r, a : a + chunk] = torch.as_tensor(c).detach().cpu().numpy()
                centres[r, a : a + chunk] = torch.as_tensor(t).detach().cpu().numpy()
    centres /= CENTRE_SCALE
    out: list[EncodedScene] = []
    pos = 0
    for s, sc in enumerate(kept):
        n = len(sc.rooms)
        ids = [r.id for r in sc.rooms]
        out.append(
            EncodedScene(
                room_ids=ids,
                labels=np.array([label_index(r.label) for r in sc.rooms], dtype=np.int64),
                centres=centres[:, pos : pos + n].copy(),
                codes=codes[:, pos : pos + n].copy(),
                edges=edge_matrix(ids, sc.connections),
                origin=origins[s],
                rotations=tuple(rotations),
            )
        )
        pos += n
    return out, skipped


def _unusable(scene: SceneGraph, max_rooms: int) -> str | None:
    """Why a scene cannot be a training scene (None: it can)."""
    if not scene.rooms:
        return "no_rooms"
    if len(scene.rooms) > max_rooms:
        return "too_many_rooms"
    if any(r.label is None for r in scene.rooms):
        return "unknown_label"
    return None


def usable_scenes(scenes: list[SceneGraph], max_rooms: int = MAX_ROOMS) -> list[SceneGraph]:
    """The scenes :func:`encode_dataset` keeps, in the same order."""
    return [sc for sc in scenes if _unusable(sc, max_rooms) is None]


def _pack(encoded: list[EncodedScene]) -> dict:
    return {
        "version": CACHE_VERSION,
        "counts": torch.tensor([e.num_rooms for e in encoded], dtype=torch.long),
        "labels": torch.as_tensor(np.concatenate([e.labels for e in encoded])),
        "centres": torch.as_tensor(np.concatenate([e.centres for e in encoded], axis=1)),
        "codes": torch.as_tensor(np.concatenate([e.codes for e in encoded], axis=1)),
        "edges": [torch.as_tensor(e.edges) for e in encoded],
        "origins": torch.as_tensor(np.stack([e.origin for e in encoded])),
        "ids": [e.room_ids for e in encoded],
        "rotations": list(encoded[0].rotations) if encoded else list(ROTATIONS),
    }


def _unpack(data: dict) -> list[EncodedScene]:
    out, pos = [], 0
    rotations = tuple(int(r) for r in data["rotations"])
    for s, n in enumerate(data["counts"].tolist()):
        out.append(
            EncodedScene(
                room_ids=list(data["ids"][s]),
                labels=data["labels"][pos : pos + n].numpy(),
                centres=data["centres"][:, pos : pos + n].numpy(),
                codes=data["codes"][:, pos : pos + n].numpy(),
                edges=data["edges"][s].numpy(),
                origin=data["origins"][s].numpy(),
                rotations=rotations,
            )
        )
        pos += n
    return out


def load_encoded(
    data_file: str | Path,
    codec: ShapeCodecLike,
    codec_sha256: str,
    cache_dir: str | Path | None = None,
    max_rooms: int = MAX_ROOMS,
) -> tuple[list[EncodedScene], dict]:
    """Encoded scenes of one split file (e.g. ``data/synth/train.jsonl``), cached in
    ``cache_dir`` when given. Returns (scenes, info)."""
    path = Path(data_file)
    if not path.exists():
        raise InputError(f"{path}: no such data file")
    key = None
    cache = None
    if cache_dir is not None and path.is_file():
        key = hashlib.sha256(
            f"{sha256_file(path)}:{codec_sha256}:{max_rooms}:{CACHE_VERSION}".encode()
        ).hexdigest()[:16]
        cache = Path(cache_dir) / f"room_codes_{path.stem}_{key}.pt"
        if cache.is_file():
            try:
                data = torch.load(cache, map_location="cpu", weights_only=True)
                return _unpack(data), {"cache": str(cache), "cached": True}
            except Exception:  # a corrupt cache is rebuilt
                pass
    scenes = [scene for _, scene in load_scenes(path)]
    encoded, skipped = encode_dataset(scenes, codec, max_rooms=max_rooms)
    info = {"scenes": len(scenes), "kept": len(encoded), "skipped": skipped, "cached": False}
    if cache is not None and encoded:
        buffer = io.BytesIO()
        torch.save(_pack(encoded), buffer)
        atomic_write_bytes(cache, buffer.getvalue())
        info["cache"] = str(cache)
    return encoded, info


def make_collate(max_rooms: int = MAX_ROOMS, augment: bool = True):
    """The training loop's ``collate(items, rng) -> dict``: random rotation and slot order."""

    def collate_fn(items: list[EncodedScene], rng: np.random.Generator) -> dict:
        if augment:
            rot = [int(rng.integers(0, len(it.rotations))) for it in items]
            perms = [rng.permutation(max_rooms) for _ in items]
        else:
            rot, perms = [0] * len(items), None
        b = collate(items, rotation_index=rot, max_rooms=max_rooms, permutations=perms)
        return {f: getattr(b, f) for f in ("labels", "centres", "codes", "edges", "occupied")}

    return collate_fn


def batch_from_dict(batch: dict) -> SlotBatch:
    """The :class:`SlotBatch` of a collated dict."""
    return SlotBatch(
        labels=batch["labels"],
        centres=batch["centres"],
        codes=batch["codes"],
        edges=batch["edges"],
        occupied=batch["occupied"],
    )


# ---------------------------------------------------------------------- conditional training
# The conditional denoiser trains on scenes masked on the fly. The costly part of a mask (the
# shapely clipping of rectangular patches and robot walks) is drawn once per scene into a
# pool (:func:`observation_pool`, cached like the codes); each step then draws a pattern, one
# pooled mask where the pattern needs one, and cheap per-room choices (labels and objects
# known or not) with numpy, and builds the tensors with
# :func:`sgpredict.rooms.observation.slot_features`, the function completion uses.

POOL_VERSION = 1
PATTERNS = ("drop", "patch", "walk", "full", "one_hidden")
#: Frames of examples with a frontier (:class:`MaskingOptions`); completion centres such an
#: input on its reference footprint's box, an estimate of the building's centre, for a model
#: trained in ``estimate`` (:mod:`sgpredict.rooms.predictor`).
FRAMES = ("seen", "estimate")
_STATUS_CODE = {"removed": 0, "observed": 1, "partial": 2, "door": 3}


@dataclass
class MaskingOptions:
    """How conditional training examples are drawn (probabilities of the patterns sum to 1).

    ``drop``: the condition dropped (all-zero observation, the building-centred frame of
    unconditional training, so one checkpoint also serves generation); ``patch``: the
    rectangular-patch protocol of :mod:`sgpredict.data.masking`; ``walk``: a robot-like walk
    (:func:`~sgpredict.data.masking.walk_room_mask`); ``full``: every room observed (no
    frontier: nothing to add); ``one_hidden``: one room hidden, all others observed.
    """

    drop: float = 0.15
    patch: float = 0.3
    walk: float = 0.3
    full: float = 0.1
    one_hidden: float = 0.15
    #: probability that an example keeps every given label; otherwise each label of a seen
    #: room is kept with a probability drawn from label_keep (uniform range)
    all_labels: float = 0.5
    label_keep: tuple[float, float] = (0.2, 1.0)
    #: probability that an example knows no object at all / every seen room's objects;
    #: otherwise each seen room's objects are known with probability room_objects
    no_objects: float = 0.2
    all_objects: float = 0.6
    room_objects: float = 0.7
    #: probability that a room seen only through its door is given as UNSEEN (else left out)
    door_known: float = 0.5
    #: probability that the hidden room of "one_hidden" is given as UNSEEN (else left out)
    hidden_known: float = 0.2
    #: the frame of "patch" and "walk" examples (those with a frontier): ``seen``, centred on
    #: the seen outlines; ``estimate``, centred on an estimate of the whole building's centre,
    #: its error drawn per example (:data:`FRAMES`). The other patterns keep the seen frame,
    #: which for them is about the building's own.
    frame: str = "seen"
    #: ``estimate``: per-axis standard deviation (metres) of the estimate's error
    frame_error: float = 2.0
    #: probability that a "patch" or "walk" example is drawn from the pooled masks with a
    #: retrieved layout and told it (reference inputs; the frame is then completion's
    #: reference frame, centred on the retrieved footprint). 0: never.
    reference: float = 0.0
    #: a retrieved room not matched to an input room shares its slot with the hidden room
    #: of the truth nearest to it when their centres lie within this distance (metres;
    #: one-to-one, nearest first), else takes a slot of its own
    reference_match: float = 4.0

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, got {self.frame!r}")

    def probabilities(self) -> np.ndarray:
        p = np.array([getattr(self, k) for k in PATTERNS], dtype=np.float64)
        if (p < 0).any() or p.sum() <= 0:
            raise ValueError("masking pattern probabilities must be >= 0 with a positive sum")
        return p / p.sum()


class ReferenceSource(Protocol):
    """Where a pool's retrieved layouts come from (a
    :class:`sgpredict.baselines.retrieval.RetrievalCompleter` over the training scenes)."""

    def reference_layout(
        self, scene: SceneGraph, exclude: int | None = None
    ) -> ReferenceLayout | None: ...


@dataclass(frozen=True)
class PoolReference:
    """Retrieved layouts for pooled masks: the first ``patches`` patch masks and ``walks``
    walks of each scene with a frontier get the layout ``source`` retrieves for them; with
    ``leave_one_out`` scene i of the pool is entry i of the source's index and is never
    retrieved for itself."""

    source: ReferenceSource
    patches: int = 2
    walks: int = 3
    leave_one_out: bool = True
    key: str = ""


def masked_for_retrieval(scene: SceneGraph, status: list[str], seen: list) -> SceneGraph:
    """The partial scene a mask leaves, as retrieval reads it: its observed rooms whole, its
    partial rooms as their seen part (labels kept), the connections between them."""
    rooms = []
    for room, st, piece in zip(scene.rooms, status, seen, strict=True):
        if st == "observed":
            rooms.append(room.model_copy(update={"status": "observed"}))
        elif st == "partial" and piece is not None and not piece.is_empty:
            poly = [(float(x), float(y)) for x, y in piece.exterior.coords[:-1]]
            rooms.append(room.model_copy(update={"status": "partial", "polygon": poly}))
    kept = {r.id for r in rooms}
    links = [c for c in scene.connections if c.source in kept and c.target in kept]
    return SceneGraph(rooms=rooms, connections=links)


def _pool_references(
    scene: SceneGraph, index: int, masks: list, patches: int, ref: PoolReference, max_rooms: int
) -> dict:
    """Retrieved layouts of the pooled ``masks`` of ``scene`` (the first ``patches`` are
    patches): per mask the retrieved rooms' boxes (M, R, 4), category (M, R; -1: none),
    the scene room each was matched to (M, R; -1: none) and the frame centre (M, 2) of
    completion's reference frame; ``ref_rooms`` (M,) is 0 for a mask without one."""
    M, R = len(masks), max_rooms
    boxes = np.zeros((M, R, 4), dtype=np.float32)
    labels = np.full((M, R), -1, dtype=np.int64)
    match = np.full((M, R), -1, dtype=np.int64)
    origin = np.zeros((M, 2), dtype=np.float32)
    count = np.zeros(M, dtype=np.int64)
    chosen = list(range(min(ref.patches, patches)))
    chosen += list(range(patches, min(patches + ref.walks, M)))
    ids = {r.id: i for i, r in enumerate(scene.rooms)}
    for m in chosen:
        part = masked_for_retrieval(scene, masks[m].status, masks[m].seen)
        if not any(r.status == "partial" for r in part.rooms):
            continue  # no frontier: completion uses the seen frame and no reference
        layout = ref.source.reference_layout(part, index if ref.leave_one_out else None)
        if layout is None:
            continue
        x0, y0, x1, y1 = layout.footprint.bounds
        origin[m] = (0.5 * (x0 + x1), 0.5 * (y0 + y1))
        matched = {j: ids[rid] for rid, j in layout.matches.items()}
        for j, (label, polygon) in enumerate(layout.rooms[:R]):
            boxes[m, j] = polygon_box(polygon)
            labels[m, j] = label_index(label)
            match[m, j] = matched.get(j, -1)
        count[m] = min(len(layout.rooms), R)
    return {"ref_rooms": count, "ref_boxes": boxes, "ref_labels": labels, "ref_match": match,
            "ref_origin": origin}  # fmt: skip


def _scene_pool(
    scene: SceneGraph,
    seed: int,
    index: int,
    patches: int,
    walks: int,
    reference: PoolReference | None = None,
    max_rooms: int = MAX_ROOMS,
) -> dict:
    """Pooled masks of one scene: per mask room status (M, n), seen boxes (M, n, 4) and seen
    object counts (M, n, 31); the rooms' own boxes (n, 4) and object counts (n, 31); with
    ``reference``, the retrieved layouts of some masks (:func:`_pool_references`)."""
    from ..data.masking import patch_room_mask, walk_room_mask

    rng = np.random.default_rng([int(seed), int(index), 41])
    ids = [r.id for r in scene.rooms]
    room_boxes = np.stack([polygon_box(r.polygon) for r in scene.rooms]).astype(np.float32)
    pairs = [(o.room, o.label) for o in scene.objects]
    masks = [patch_room_mask(scene, rng) for _ in range(patches)]
    masks += [walk_room_mask(scene, rng) for _ in range(walks)]
    M, n = len(masks), len(ids)
    status = np.zeros((M, n), dtype=np.int8)
    boxes = np.zeros((M, n, 4), dtype=np.float32)
    bags = np.zeros((M, n, NUM_OBJECT_LABELS), dtype=np.uint8)
    for m, mask in enumerate(masks):
        status[m] = [_STATUS_CODE[s] for s in mask.status]
        for i, s in enumerate(mask.status):
            if s == "observed":
                boxes[m, i] = room_boxes[i]
            elif s == "partial" and mask.seen[i] is not None:
                boxes[m, i] = np.asarray(mask.seen[i].bounds, dtype=np.float32)
        seen = [p for p, ok in zip(pairs, mask.objects_seen, strict=True) if ok]
        bags[m] = np.minimum(object_bags(ids, seen), 255).astype(np.uint8)
    out = {
        "status": status,
        "boxes": boxes,
        "bags": bags,
        "room_boxes": room_boxes,
        "room_bags": object_bags(ids, pairs),
        "patches": np.array(patches),
    }
    if reference is not None:
        out.update(_pool_references(scene, index, masks, patches, reference, max_rooms))
    return out


_POOL_SCENES: list[SceneGraph] = []
_POOL_REFERENCE: list[PoolReference | None] = [None]


def _pool_worker(args: tuple[int, int, int, int, int]) -> dict:
    i, seed, patches, walks, max_rooms = args
    return _scene_pool(_POOL_SCENES[i], seed, i, patches, walks, _POOL_REFERENCE[0], max_rooms)


def observation_pool(
    scenes: list[SceneGraph],
    seed: int = 0,
    patches: int = 6,
    walks: int = 10,
    workers: int = 1,
    reference: PoolReference | None = None,
    max_rooms: int = MAX_ROOMS,
) -> list[dict]:
    """Pooled masks of every scene (see :func:`_scene_pool`), ``patches`` rectangular-patch
    masks and ``walks`` robot walks each; scene i's draws depend on (seed, i) only, so the
    pool is the same however many ``workers`` processes build it."""
    global _POOL_SCENES
    jobs = [(i, seed, patches, walks, max_rooms) for i in range(len(scenes))]
    if workers <= 1 or len(scenes) < 64:
        pools = [_scene_pool(sc, seed, i, patches, walks, reference, max_rooms)
                 for i, sc in enumerate(scenes)]  # fmt: skip
    else:
        import multiprocessing as mp

        _POOL_SCENES = scenes
        _POOL_REFERENCE[0] = reference
        try:  # numpy arrays travel between processes (torch tensors would need shared fds)
            with mp.get_context("fork").Pool(workers) as pool:
                pools = pool.map(_pool_worker, jobs, chunksize=8)
        finally:
            _POOL_SCENES = []
            _POOL_REFERENCE[0] = None
    return [{k: torch.from_numpy(np.asarray(v)) for k, v in p.items()} for p in pools]


def attach_pool(
    data_file: str | Path,
    encoded: list[EncodedScene],
    cache_dir: str | Path | None,
    seed: int = 0,
    patches: int = 6,
    walks: int = 10,
    workers: int = 1,
    max_rooms: int = MAX_ROOMS,
    reference: PoolReference | None = None,
) -> dict:
    """Give every encoded scene of ``data_file`` its pooled masks (``extra["pool"]``), from
    the cache in ``cache_dir`` when it holds them; with ``reference`` also retrieved
    layouts (:func:`_pool_references`). Returns info."""
    path = Path(data_file)
    cache = None
    if cache_dir is not None:
        ref_key = "" if reference is None else (
            f":ref{reference.patches},{reference.walks},{reference.leave_one_out},{reference.key}"
        )  # fmt: skip
        key = hashlib.sha256(
            f"{sha256_file(path)}:{seed}:{patches}:{walks}:{max_rooms}:{POOL_VERSION}"
            f"{ref_key}".encode()
        ).hexdigest()[:16]
        cache = Path(cache_dir) / f"observation_pool_{path.stem}_{key}.pt"
    pools = None
    if cache is not None and cache.is_file():
        try:
            pools = torch.load(cache, map_location="cpu", weights_only=True)
        except Exception:  # a corrupt cache is rebuilt
            pools = None
    cached = pools is not None
    if pools is None:
        scenes = usable_scenes([sc for _, sc in load_scenes(path)], max_rooms)
        if len(scenes) != len(encoded) or any(
            [r.id for r in sc.rooms] != e.room_ids for sc, e in zip(scenes, encoded, strict=True)
        ):
            raise InputError(f"{path}: the scenes do not match their encoded rooms")
        pools = observation_pool(scenes, seed, patches, walks, workers, reference, max_rooms)
        if cache is not None:
            buffer = io.BytesIO()
            torch.save(pools, buffer)
            atomic_write_bytes(cache, buffer.getvalue())
    if len(pools) != len(encoded):
        raise InputError(f"{cache}: the observation pool does not match the data")
    for e, p in zip(encoded, pools, strict=True):
        e.extra["pool"] = p
    return {"pool": None if cache is None else str(cache), "cached": cached}


def draw_observation(
    item: EncodedScene, rng: np.random.Generator, opts: MaskingOptions, pattern: str | None = None
) -> dict | None:
    """One random observation of a training scene (None: the condition is dropped).

    Returns per room (the scene's n rooms) ``flags``, ``labels`` (UNKNOWN_LABEL where not
    given), ``boxes`` (seen bounding boxes, metres, the scene's coordinates), ``bags`` and
    ``objects_known``, the ``edges`` states and the frame ``origin`` (the bounding-box centre
    of the seen outlines, or for ``opts.frame == "estimate"`` and an example with a frontier
    the building's centre plus a drawn error: the completion frame), plus the ``pattern``
    drawn.
    """
    pool = item.extra["pool"]
    n = item.num_rooms
    if pattern is None:
        pattern = PATTERNS[int(rng.choice(len(PATTERNS), p=opts.probabilities()))]
    if pattern == "one_hidden" and n < 2:
        pattern = "full"
    if pattern == "drop":
        return None
    room_boxes = pool["room_boxes"].numpy().astype(np.float64)
    reference = None
    if pattern in ("patch", "walk"):
        P = int(pool["patches"])
        M = pool["status"].shape[0]
        lo, hi = (0, P) if pattern == "patch" else (P, M)
        if hi <= lo:  # no pooled mask of this kind: a patch or a walk, whichever exists
            lo, hi = 0, M
        with_ref = []
        if opts.reference > 0 and "ref_rooms" in pool and rng.random() < opts.reference:
            with_ref = [k for k in range(lo, hi) if int(pool["ref_rooms"][k]) > 0]
        if with_ref:
            m = int(with_ref[int(rng.integers(len(with_ref)))])
            r = int(pool["ref_rooms"][m])
            reference = {
                "boxes": pool["ref_boxes"][m, :r].numpy().astype(np.float64),
                "labels": pool["ref_labels"][m, :r].numpy().astype(np.int64),
                "match": pool["ref_match"][m, :r].numpy().astype(np.int64),
                "origin": pool["ref_origin"][m].numpy().astype(np.float64),
            }
        else:
            m = int(rng.integers(lo, hi))
        status = pool["status"][m].numpy().astype(np.int64)
        flags = np.full(n, FREE, dtype=np.int64)
        flags[status == 1] = OBSERVED
        flags[status == 2] = PARTIAL
        door = status == 3
        flags[door & (rng.random(n) < opts.door_known)] = UNSEEN
        boxes = pool["boxes"][m].numpy().astype(np.float64)
        bags = pool["bags"][m].numpy().astype(np.float32)
    else:
        flags = np.full(n, OBSERVED, dtype=np.int64)
        if pattern == "one_hidden":
            h = int(rng.integers(n))
            flags[h] = UNSEEN if rng.random() < opts.hidden_known else FREE
        boxes = room_boxes
        bags = pool["room_bags"].numpy().astype(np.float32)
    held = flags != FREE
    seen = (flags == OBSERVED) | (flags == PARTIAL)
    # labels: all given, or each seen room's with a drawn probability; UNSEEN rooms' rarely
    labels = np.full(n, UNKNOWN_LABEL, dtype=np.int64)
    if rng.random() < opts.all_labels:
        keep = seen.copy()
    else:
        keep = seen & (rng.random(n) < float(rng.uniform(*opts.label_keep)))
    keep |= (flags == UNSEEN) & (rng.random(n) < 0.3)
    labels[keep] = item.labels[keep]
    u = rng.random()
    if u < opts.no_objects:
        objects_known = np.zeros(n, dtype=bool)
    elif u < opts.no_objects + opts.all_objects:
        objects_known = seen.copy()
    else:
        objects_known = seen & (rng.random(n) < opts.room_objects)
    origin = observation_origin(boxes, flags)
    if origin is None:  # nothing seen (only UNSEEN rooms): the building's own frame
        origin = np.asarray(item.origin, dtype=np.float64)
    elif reference is not None:  # completion's reference frame: the retrieved footprint's
        origin = reference["origin"]
    elif opts.frame == "estimate" and pattern in ("patch", "walk"):
        # the building's centre as an estimate gives it: the truth plus a drawn error
        error = rng.normal(0.0, float(opts.frame_error), size=2)
        origin = np.asarray(item.origin, dtype=np.float64) + error
    return {
        "pattern": pattern,
        "flags": flags,
        "labels": labels,
        "boxes": boxes,
        "bags": bags * held[:, None],
        "objects_known": objects_known,
        "edges": edge_states(flags, item.edges),
        "origin": origin,
        "reference": reference,
    }


def reference_slot_assignment(
    reference: dict, flags: np.ndarray, room_boxes: np.ndarray, slots: np.ndarray,
    free_slots: np.ndarray, max_distance: float,
) -> SlotReference:  # fmt: skip
    """The slots of a training example's retrieved rooms (``reference`` of
    :func:`draw_observation`): one matched to an input room in that room's slot
    (``slots[r]``); the others each with the nearest hidden room of the truth (FREE in
    ``flags``, centres within ``max_distance`` metres, one-to-one, nearest pair first), so
    that the slot's target is the room the retrieval guessed; the rest in ``free_slots`` (no
    room of the truth: their target is empty), in order, those beyond the last left out."""
    match = reference["match"]
    r_boxes = reference["boxes"]
    r_centre = 0.5 * (r_boxes[:, :2] + r_boxes[:, 2:])  # (R, 2)
    t_centre = 0.5 * (room_boxes[:, :2] + room_boxes[:, 2:])  # (n, 2)
    slot_of = np.full(len(match), -1, dtype=np.int64)
    slot_of[match >= 0] = slots[match[match >= 0]]
    loose = np.flatnonzero(match < 0)
    hidden = np.flatnonzero(np.asarray(flags) == FREE)
    if len(loose) and len(hidden):
        d = np.linalg.norm(r_centre[loose, None, :] - t_centre[None, hidden, :], axis=-1)
        taken_r, taken_h = set(), set()
        for f in np.argsort(d, axis=None, kind="stable"):
            a, b = divmod(int(f), len(hidden))
            if d[a, b] > max_distance:
                break
            if a in taken_r or b in taken_h:
                continue
            taken_r.add(a)
            taken_h.add(b)
            slot_of[loose[a]] = slots[hidden[b]]
    spare = iter(free_slots.tolist())
    for j in np.flatnonzero(slot_of < 0):
        slot_of[j] = next(spare, -1)
    keep = slot_of >= 0
    return SlotReference(r_boxes[keep], reference["labels"][keep], slot_of[keep])


def make_conditional_collate(
    max_rooms: int = MAX_ROOMS,
    opts: MaskingOptions | None = None,
    augment: bool = True,
    with_reference: bool = False,
):
    """The loop's ``collate`` for the conditional denoiser: as :func:`make_collate` (random
    rotation and slot order), plus a random observation per scene (:func:`draw_observation`)
    whose frame the scene is moved to, and its tensors ``obs_nodes`` (B, N, F) and
    ``obs_edges`` (B, P, 3); ``with_reference``: F with the reference channels, filled for
    examples drawn with a retrieved layout (:func:`reference_slot_assignment`)."""
    opts = opts or MaskingOptions()

    def collate_fn(items: list[EncodedScene], rng: np.random.Generator) -> dict:
        moved: list[EncodedScene] = []
        obs_nodes, obs_edges = [], []
        perms = []
        for it in items:
            r = int(rng.integers(0, len(it.rotations))) if augment else 0
            perm = rng.permutation(max_rooms) if augment else np.arange(max_rooms)
            k = int(it.rotations[r])
            centres = it.centres[r].astype(np.float64)  # (n, 2) building frame, rotated
            codes = it.codes[r]  # (n, D)
            obs = draw_observation(it, rng, opts)
            if obs is not None:  # the completion frame: centred on the seen outlines
                shift = rotate90(obs["origin"] - np.asarray(it.origin), k) / CENTRE_SCALE
                centres = centres - shift[None, :]
            centres = centres.astype(np.float32)
            moved.append(
                EncodedScene(
                    room_ids=it.room_ids, labels=it.labels, centres=centres[None],
                    codes=codes[None], edges=it.edges, origin=it.origin, rotations=(k,),
                )
            )  # fmt: skip
            perms.append(perm)
            D = codes.shape[-1]
            if obs is None:
                nodes = np.zeros((max_rooms, node_features(D, with_reference)), np.float32)
                edges = np.zeros((max_rooms * (max_rooms - 1) // 2, 3), dtype=np.float32)
            else:
                inverse = np.argsort(perm)  # room r (old slot r) -> its new slot
                ref = None
                if with_reference and obs["reference"] is not None:
                    ref = reference_slot_assignment(
                        obs["reference"], obs["flags"],
                        it.extra["pool"]["room_boxes"].numpy().astype(np.float64),
                        inverse[: it.num_rooms], inverse[it.num_rooms :], opts.reference_match,
                    )  # fmt: skip
                nodes, edges = slot_features(
                    obs["flags"], obs["labels"], obs["boxes"],
                    np.concatenate([centres, codes], axis=1), obs["bags"],
                    obs["objects_known"], obs["edges"], obs["origin"], rotation=k,
                    max_rooms=max_rooms, slots=inverse[: it.num_rooms], reference=ref,
                    with_reference=with_reference,
                )  # fmt: skip
            obs_nodes.append(nodes)
            obs_edges.append(edges)
        b = collate(moved, rotation_index=None, max_rooms=max_rooms, permutations=perms)
        out = {f: getattr(b, f) for f in ("labels", "centres", "codes", "edges", "occupied")}
        out["obs_nodes"] = torch.from_numpy(np.stack(obs_nodes))
        out["obs_edges"] = torch.from_numpy(np.stack(obs_edges))
        return out

    return collate_fn


def observation_from_dict(batch: dict) -> Observation | None:
    """The :class:`Observation` of a collated dict (None when it holds none)."""
    if "obs_nodes" not in batch:
        return None
    return Observation(batch["obs_nodes"], batch["obs_edges"])
