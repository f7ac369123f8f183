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
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path

import numpy as np
import torch

from ..errors import InputError
from ..io.files import atomic_write_bytes, sha256_file
from ..io.json import load_scenes
from ..schema import SceneGraph
from .encoding import (
    CENTRE_SCALE,
    MAX_ROOMS,
    EncodedScene,
    ShapeCodecLike,
    SlotBatch,
    collate,
    edge_matrix,
    label_index,
    rotate90,
    scene_origin,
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
        if not sc.rooms:
            skipped["no_rooms"] += 1
        elif len(sc.rooms) > max_rooms:
            skipped["too_many_rooms"] += 1
        elif any(r.label is None for r in sc.rooms):
            skipped["unknown_label"] += 1
        else:
            kept.append(sc)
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
