"""ObjectPredictor: furnish the rooms of a scene graph with the object-layer diffusion model.

For every room whose category is known, the objects already in the scene are the observed
slots; the reverse diffusion (respaced, ``steps`` network calls) predicts the other slots around
them, and every slot that does not decode as empty becomes a new object with status
``predicted``. Observed objects are returned unchanged (copied verbatim from the input); a room
that already holds M = 21 objects gets nothing new; an empty room gets a full furnishing. All
rooms of a scene are denoised in one batch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely
import torch

from ..errors import InputError
from ..schema import SceneGraph, SceneObject
from .counts import CountPrior, room_area
from .encoding import (
    MAX_OBJECTS,
    ObjectBounds,
    collate,
    decode_slots,
    encode_room,
)
from .guidance import ObjectGuidance, room_polygons
from .model import ObjectLayoutDiffusion, ObjectModelConfig
from .placement import (
    RAW_METADATA_KEY,
    SNAP_MAX_GAP,
    corner_offsets,
    merge_raw_records,
    place_inside,
    raw_record,
    snap_to_centre,
    snap_to_wall,
    wall_direction,
)

#: File name of the bundled checkpoint (trained on the synthetic training split; see
#: checkpoints/objects.md), found by :func:`sgpredict.checkpoints.bundled_checkpoint_dir`.
DEFAULT_CHECKPOINT_NAME = "objects.pt"


def default_checkpoint() -> Path:
    """Path of the bundled object-layer checkpoint (it may be missing in a bare checkout)."""
    from ..checkpoints import bundled_checkpoint_dir

    return bundled_checkpoint_dir() / DEFAULT_CHECKPOINT_NAME


#: ``kind`` recorded in object-layer checkpoints.
CHECKPOINT_KIND = "objects"


class ObjectPredictor:
    """A trained object-layer model with the bounds it was trained with."""

    def __init__(
        self,
        model: ObjectLayoutDiffusion,
        bounds: ObjectBounds,
        device: str | torch.device = "cpu",
        fit_to_room: bool = True,
    ) -> None:
        self.device = torch.device(device)
        #: Ours, not MiDiffusion's: square predicted objects to the walls and move those that
        #: poke out of their room back inside (:mod:`sgpredict.objects.placement`); objects
        #: that fit nowhere are dropped. ``False`` gives the raw decoded objects.
        self.fit_to_room = fit_to_room
        #: With the clean-up on, record in the scene's metadata (key
        #: :data:`~sgpredict.objects.placement.RAW_METADATA_KEY`) the raw pose of every
        #: predicted object the clean-up moved or turned and the objects it dropped, so the
        #: raw and the cleaned layouts of one sample can both be evaluated.
        self.record_raw = True
        #: Object counts drawn from the training distribution per room category and area
        #: (:mod:`sgpredict.objects.counts`) instead of the network's empty class; None = the
        #: network decides. Read from the checkpoint's ``count_prior`` when it has one.
        self.count_prior: CountPrior | None = None
        #: Placement guidance inside the reverse chain (:mod:`sgpredict.objects.guidance`):
        #: keyword arguments of :class:`~sgpredict.objects.guidance.ObjectGuidance`, or None.
        self.guidance: dict | None = None
        #: Wall snapping in the clean-up (``{"categories": [...], "max_gap": m}``): predicted
        #: objects of the categories that stand against a wall in the training data
        #: (:func:`~sgpredict.objects.placement.wall_categories`) and lie within ``max_gap``
        #: of one are moved back onto it, facing into the room. None = no snapping. Read from
        #: the checkpoint's ``wall_snap`` when it has one.
        self.wall_snap: dict | None = None
        #: Centre snapping in the clean-up (``{"categories": [...], "max_distance": m}``): per
        #: category that hangs at the room's centroid in the training data
        #: (:func:`~sgpredict.objects.placement.centre_categories`), the predicted object
        #: nearest it is moved onto it. None = no centre snapping. Read from the checkpoint's
        #: ``centre_snap`` when it has one.
        self.centre_snap: dict | None = None
        self.model = model.to(self.device).eval()
        self.bounds = bounds
        self.meta: dict = {}  # provenance recorded in the checkpoint (data, steps, losses)
        self.sha256 = ""

    # ----------------------------------------------------------------- loading
    @classmethod
    def from_checkpoint(
        cls, path: str | Path | None = None, device: str | torch.device = "cpu"
    ) -> ObjectPredictor:
        """Load a checkpoint written by ``sgpredict train objects`` (default: the bundled one).

        The file is verified (SHA-256) and read with ``torch.load(weights_only=True)`` by
        :func:`sgpredict.checkpoints.load_checkpoint`.
        """
        from ..checkpoints import load_checkpoint

        path = Path(path) if path is not None else default_checkpoint()
        if not path.exists():
            raise InputError(f"{path}: object-layer checkpoint not found")
        ckpt = load_checkpoint(path)
        if ckpt.config.get("kind") != CHECKPOINT_KIND:
            raise InputError(
                f"{path}: not an object-layer checkpoint (kind {ckpt.config.get('kind')!r})"
            )
        predictor = cls.from_state(ckpt.config, ckpt.state_dict, device=device)
        predictor.meta = dict(ckpt.meta)
        predictor.sha256 = ckpt.sha256
        return predictor

    @classmethod
    def from_state(
        cls, config: dict, state_dict: dict, device: str | torch.device = "cpu"
    ) -> ObjectPredictor:
        """Build from a checkpoint's config dict (``model`` and ``bounds``) and weights."""
        try:
            model = ObjectLayoutDiffusion(ObjectModelConfig.from_dict(config["model"]))
            model.load_state_dict(state_dict)
            bounds = ObjectBounds.from_dict(config["bounds"])
            prior = config.get("count_prior")
            count_prior = CountPrior.from_dict(prior) if prior else None
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise InputError(f"not an object-layer checkpoint: {exc}") from exc
        predictor = cls(model, bounds, device=device)
        predictor.count_prior = count_prior
        guidance = config.get("guidance")
        predictor.guidance = dict(guidance) if guidance else None
        snap = config.get("wall_snap")
        predictor.wall_snap = dict(snap) if snap else None
        centre = config.get("centre_snap")
        predictor.centre_snap = dict(centre) if centre else None
        return predictor

    # ----------------------------------------------------------------- prediction
    def furnish(
        self,
        scene: SceneGraph,
        seed: int = 0,
        rooms: list[str] | None = None,
        steps: int | None = None,
    ) -> SceneGraph:
        """A copy of ``scene`` with predicted objects added to each room of known category
        (or only to the rooms listed in ``rooms``), observed objects kept as they are.

        ``seed`` makes the result reproducible; ``steps`` is the number of reverse steps
        (default: the checkpoint's ``sample_steps``).
        """
        return self.furnish_many([scene], seed=seed, rooms=[rooms], steps=steps)[0]

    def furnish_many(
        self,
        scenes: list[SceneGraph],
        seed: int = 0,
        rooms: list[list[str] | None] | None = None,
        steps: int | None = None,
        batch_rooms: int = 256,
    ) -> list[SceneGraph]:
        """:meth:`furnish` for several scenes, their rooms denoised together in batches of at
        most ``batch_rooms`` rooms (faster for evaluation). ``rooms[i]`` limits scene i.

        One generator seeded with ``seed`` drives the whole call, so a scene's result depends
        on the other scenes of the call (for one scene this is exactly :meth:`furnish`).
        """
        if steps is not None and not 1 <= int(steps) <= self.model.cfg.num_steps:
            raise InputError(f"steps must be in 1..{self.model.cfg.num_steps}, got {steps}")
        outs = [scene.model_copy(deep=True) for scene in scenes]
        targets: list[tuple[int, object, list[SceneObject]]] = []
        for i, out in enumerate(outs):
            by_id = out.room_by_id()
            listed = rooms[i] if rooms is not None else None
            if listed is not None:
                unknown = [r for r in listed if r not in by_id]
                if unknown:
                    raise InputError(f"no room with id {unknown[0]!r} in the scene")
            wanted = set(listed) if listed is not None else set(by_id)
            for room in out.rooms:
                if room.id not in wanted or room.label is None:
                    continue
                observed = out.objects_in(room.id)
                if len(observed) >= MAX_OBJECTS:
                    continue  # a full room: nothing to invent
                targets.append((i, room, observed))
        generator = torch.Generator().manual_seed(int(seed))
        taken = [{o.id for o in out.objects} | {r.id for r in out.rooms} for out in outs]
        for start in range(0, len(targets), max(1, batch_rooms)):
            chunk = targets[start : start + max(1, batch_rooms)]
            self._furnish_chunk(chunk, outs, taken, steps, generator)
        return outs

    def _furnish_chunk(self, chunk, outs, taken, steps, generator) -> None:
        """Denoise one batch of (scene index, room, observed objects); append the results."""
        encoded = [encode_room(room, observed, self.bounds) for _, room, observed in chunk]
        batch = {k: v.to(self.device) for k, v in collate(encoded).items()}
        present_t = batch["present"]  # (B, M) observed slots
        known_mask, forbid = present_t, None
        if self.count_prior is not None:
            # Fix each room's object count: n - k free slots must hold an object, the rest of
            # the free slots are given as known empty slots.
            rng = np.random.default_rng(int(torch.randint(0, 2**31 - 1, (1,), generator=generator)))
            forbid = torch.zeros_like(present_t)
            for b, (_, room, _) in enumerate(chunk):
                k = int(present_t[b].sum())
                n = self.count_prior.sample(room.label, room_area(room), k, rng)
                free = torch.nonzero(~present_t[b]).flatten()
                forbid[b, free[: max(0, n - k)]] = True
            known_mask = ~forbid  # observed or forced empty
        guide = None
        if self.guidance:
            polys, _ = room_polygons([room for _, room, _ in chunk])
            scales = [self.bounds.xy_scale(room) for _, room, _ in chunk]
            guide = ObjectGuidance(
                polygons=polys.to(self.device),
                xy_scale=torch.tensor(scales, dtype=torch.float32, device=self.device),
                bounds=self.bounds,
                movable=~known_mask,
                obstacles=present_t,
                **self.guidance,
            )
        result = self.model.sample(
            batch["boundary"],
            batch["room_label"],
            known_labels=batch["labels"],
            known_geometry=batch["geometry"],
            known_mask=known_mask,
            steps=steps,
            generator=generator,
            forbid_empty=forbid,
            guide=guide,
        )
        labels = result.labels.cpu().numpy()  # (B, M)
        geometry = result.geometry.cpu().numpy()  # (B, M, 8)
        probs = result.class_probs.cpu().numpy()  # (B, M, K)
        present = known_mask.cpu().numpy()  # (B, M) slots not predicted
        records: dict[int, tuple[dict, list]] = {}
        for b, (i, room, _) in enumerate(chunk):
            free = ~present[b]  # (M,) slots to predict
            decoded = decode_slots(
                probs[b][free], labels[b][free], geometry[b][free], room, self.bounds
            )
            if self.fit_to_room:
                observed = chunk[b][2]
                pairs = fit_decoded_pairs(room, decoded, self.wall_snap, observed, self.centre_snap)
                pairs = clear_of_observed(pairs, observed)
            else:
                pairs = [(d, d) for d in decoded]
            moved, dropped = records.setdefault(i, ({}, []))
            j = 0
            for raw, placed in pairs:
                if placed is None:
                    dropped.append((room.id, *raw))
                    continue
                label, position, size, yaw = placed
                while f"{room.id}_p{j}" in taken[i]:
                    j += 1
                oid = f"{room.id}_p{j}"
                taken[i].add(oid)
                if raw[1] != position or raw[3] != yaw:
                    moved[oid] = (raw[1], raw[3])
                outs[i].objects.append(
                    SceneObject(
                        id=oid,
                        room=room.id,
                        label=label,
                        position=position,
                        size=size,
                        yaw=yaw,
                        status="predicted",
                    )
                )
        if self.fit_to_room and self.record_raw:
            for i, (moved, dropped) in records.items():
                if moved or dropped:
                    meta = outs[i].metadata
                    meta[RAW_METADATA_KEY] = merge_raw_records(
                        meta.get(RAW_METADATA_KEY), raw_record(moved, dropped)
                    )


#: Largest share of the smaller floor footprint a predicted object may share with an observed
#: object of its room after the clean-up (more, and the predicted object is dropped).
OBSERVED_OVERLAP = 0.05


def clear_of_observed(pairs: list, observed: list[SceneObject]) -> list:
    """``pairs`` (raw, cleaned) with ``cleaned`` set to None for every predicted object whose
    floor footprint overlaps an observed object's by more than :data:`OBSERVED_OVERLAP` of the
    smaller footprint (nothing is placed on, under or into observed furniture)."""
    if not observed:
        return pairs

    def foot(position, size, yaw) -> shapely.Polygon:
        return shapely.Polygon(corner_offsets(size, yaw) + np.asarray(position[:2]))

    feet = [foot(o.position, o.size, o.yaw) for o in observed]
    out = []
    for raw, placed in pairs:
        if placed is not None:
            _, position, size, yaw = placed
            f = foot(position, size, yaw)
            for g in feet:
                small = min(f.area, g.area)
                if small > 0 and f.intersection(g).area > OBSERVED_OVERLAP * small:
                    placed = None
                    break
        out.append((raw, placed))
    return out


def fit_decoded(
    room, decoded: list, wall_snap: dict | None = None, centre_snap: dict | None = None
) -> list:
    """Decoded (label, position, size, yaw) objects of ``room`` after placement clean-up."""
    pairs = fit_decoded_pairs(room, decoded, wall_snap=wall_snap, centre_snap=centre_snap)
    return [placed for _, placed in pairs if placed is not None]


def fit_decoded_pairs(
    room,
    decoded: list,
    wall_snap: dict | None = None,
    observed: list[SceneObject] = (),
    centre_snap: dict | None = None,
) -> list:
    """(raw, cleaned) for each decoded (label, position, size, yaw) object of ``room``;
    cleaned is None for an object the clean-up dropped (it fits nowhere in the room).

    ``wall_snap`` (``{"categories": [...], "max_gap": m, "slide": m}``): then each kept object
    of those categories within ``max_gap`` of a wall is moved back onto it, facing into the
    room, and up to ``slide`` along it where its spot is taken
    (:func:`~sgpredict.objects.placement.snap_to_wall`), unless that would run it into another
    object of the room (``observed`` ones included) or out of the room.

    ``centre_snap`` (``{"categories": [...], "max_distance": m}``): then per category the kept
    object nearest the room's centroid is moved onto it
    (:func:`~sgpredict.objects.placement.snap_to_centre`)."""
    poly = shapely.Polygon(room.polygon)
    if not poly.is_valid:
        poly = shapely.make_valid(poly)
    if poly.is_empty or poly.area <= 0:
        return [(d, d) for d in decoded]
    wall = wall_direction(np.asarray(room.polygon, dtype=np.float64))
    out = []
    for raw in decoded:
        label, position, size, yaw = raw
        placed = place_inside(poly, position, size, yaw, wall=wall)
        if placed is None:
            out.append((raw, None))
        else:
            out.append((raw, (label, placed.position, size, placed.yaw)))
    if wall_snap and wall_snap.get("categories"):
        out = _snap_pairs(poly, out, wall_snap, observed)
    if centre_snap and centre_snap.get("categories") and isinstance(poly, shapely.Polygon):
        taken = [(o.label, o.position) for o in observed]
        moved = snap_to_centre(poly, [placed for _, placed in out], centre_snap, taken)
        out = [(raw, placed) for (raw, _), placed in zip(out, moved, strict=True)]
    return out


def _snap_pairs(poly, pairs: list, wall_snap: dict, observed) -> list:
    """The wall-snapping pass of :func:`fit_decoded_pairs`: objects are snapped one by one,
    largest footprint first, each clear of the others as they stand."""
    cats = set(wall_snap["categories"])
    max_gap = float(wall_snap.get("max_gap", SNAP_MAX_GAP))
    slide = float(wall_snap.get("slide", 0.0))

    def foot(position, size, yaw) -> shapely.Polygon:
        return shapely.Polygon(corner_offsets(size, yaw) + np.asarray(position[:2]))

    fixed = [foot(o.position, o.size, o.yaw) for o in observed if o.label != "ceiling_lamp"]
    feet = [
        None if p is None or p[0] == "ceiling_lamp" else foot(p[1], p[2], p[3]) for _, p in pairs
    ]
    out = list(pairs)
    order = sorted(range(len(pairs)), key=lambda j: -(feet[j].area if feet[j] else 0.0))
    for k in order:
        raw, placed = out[k]
        if placed is None or placed[0] not in cats:
            continue
        label, position, size, yaw = placed
        others = fixed + [f for j, f in enumerate(feet) if j != k and f is not None]
        snapped = snap_to_wall(poly, position, size, yaw, others, max_gap, slide)
        if snapped is None:
            continue
        out[k] = (raw, (label, snapped[0], size, snapped[1]))
        feet[k] = foot(snapped[0], size, snapped[1])
    return out
