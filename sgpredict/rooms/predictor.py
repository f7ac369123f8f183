"""RoomPredictor: generate or complete the room layer of a scene graph.

The predictor wraps a trained :class:`~sgpredict.rooms.model.RoomDiffusion` and the shape
autoencoder. It

* encodes the rooms of an input scene to slots (:mod:`sgpredict.rooms.encoding`),
* builds the conditioning masks (:mod:`sgpredict.rooms.conditioning`),
* samples the reverse diffusion, several samples or scenes in one batch,
* decodes each non-empty slot back to a room: shape code -> boundary points (decoder) ->
  polygon (post-processing: outlier removal, TSP ordering, RDP, and for Manhattan data the
  axis-aligned projection) and the sampled edges to connections.

Guarantees of :meth:`RoomPredictor.complete`:

* rooms keep their ids; objects and the building of the input pass through untouched;
* observed rooms (and input rooms already marked ``predicted``) are copied verbatim from the
  input (only a null label is filled in with the predicted category);
* a partial room's final polygon is the union of its decoded completion with its observed
  polygon (so it covers what was seen); its status becomes ``predicted`` and
  ``observed_polygon`` keeps the seen polygon;
* observed connections are kept; new ones get status ``predicted``;
* unseen rooms get new ids ``pred_<k>`` and status ``predicted``; a slot whose decoded polygon
  fails the post-processing is dropped and listed in ``metadata.room_predictor.dropped``;
* with ``clip_observed`` (default; our addition, not the paper's) predicted geometry is kept
  out of the space the input has seen: new rooms and completed partial rooms lose the parts
  that lie inside the other input rooms' polygons (largest piece kept; a new room left with
  less than a quarter of its area, or under 0.5 m^2, is dropped and listed).

Clean-up of the new rooms, in order (all ours, not the paper's; :meth:`RoomPredictor.set_raw`
turns them off, ``benchmarks/cleanup_ablation.py`` measures each): sampled connections the
network does not believe in are dropped (:attr:`~RoomPredictor.min_edge_belief`); with
:attr:`~RoomPredictor.align_rooms` (off by default), walls that nearly coincide with another
room's are moved onto one line (:func:`sgpredict.geometry.align.align_walls`); overlapping
rooms are pushed apart (:mod:`sgpredict.geometry.separate`); the room graph is made connected
(:mod:`sgpredict.rooms.connectivity`); rooms are translated so connected rooms share a wall
(:func:`sgpredict.geometry.compact.compact_rooms`) and pushed apart again; what still overlaps
is clipped, smallest room first; gaps are closed and outer walls lined up by moving walls
(:func:`sgpredict.geometry.compact.snap_walls`); the final graph is made connected again
(in generation, from the maximum-belief spanning forest of the sampled connections, joined
through shared walls first: :attr:`~RoomPredictor.break_cycles`).
Input rooms never move or change.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import shapely
import torch

from ..checkpoints import (
    bundled_checkpoint,
    bundled_checkpoint_dir,
    find_by_sha256,
    load_checkpoint,
    save_checkpoint,
    verify_file,
)
from ..errors import InputError
from ..geometry.align import ALIGN_TOLERANCE, align_walls
from ..geometry.compact import DOOR_WIDTH, compact_rooms, snap_walls
from ..geometry.footprint import NOTCH_MAX_AREA, fill_notches
from ..geometry.polygons import clean_polygon, hole_free_piece, to_shapely
from ..geometry.separate import separate_rooms
from ..schema import Connection, Room, SceneGraph
from .candidates import FILENAME as CALIBRATION_FILENAME
from .candidates import CandidateCalibration, candidate_scores, load_calibration
from .conditioning import (
    DEFAULT_RHO_STEPS,
    Condition,
    UnionOperator,
    covering_union,
    known_edge_mask,
)
from .connectivity import DEFAULT_JOIN_RULE, connect_components, spanning_forest, touching_pairs
from .encoding import (
    CENTRE_SCALE,
    EMPTY_LABEL,
    MAX_ROOMS,
    NUM_LABEL_CLASSES,
    UNKNOWN_LABEL,
    NormalisedCodec,
    ShapeCodecLike,
    label_index,
    label_name,
    scene_origin,
    symmetric_from_upper,
)
from .guidance import DEFAULT_GUIDANCE, LayoutGuidance
from .model import RoomDiffusion, SampleOutput
from .variants import get_variant

CHECKPOINT_KIND = "rooms"
#: Reverse steps used when ``steps`` is not given (respaced from the 1,000 training steps).
DEFAULT_SAMPLING_STEPS = 100
#: Default :attr:`RoomPredictor.min_edge_belief`: keep sampled connections more likely than not.
DEFAULT_MIN_EDGE_BELIEF = 0.5
#: Default :attr:`RoomPredictor.generation_join_rule` (see
#: :data:`sgpredict.rooms.connectivity.JOIN_RULES`): pieces of a generated room graph are
#: joined through rooms that share a wall first, then through hubs.
GENERATION_JOIN_RULE = "wall-hubs"
#: Default :attr:`RoomPredictor.min_push_fraction`: every overlap is pushed apart. Clipping
#: the slight ones helps re-decoded real layouts but not sampled ones (docs/results.md, "What
#: the decoding costs").
DEFAULT_MIN_PUSH_FRACTION = 0.0

ToPolygon = Callable[[np.ndarray], np.ndarray | None]


def postprocess_to_polygon(manhattan: bool) -> ToPolygon:
    """The project's post-processing (``geometry.postprocess.points_to_polygon``) as a function
    of a decoded point cloud (P, 2) returning a polygon (V, 2) or None when it fails."""
    from ..geometry.postprocess import points_to_polygon

    def convert(points: np.ndarray) -> np.ndarray | None:
        try:
            result = points_to_polygon(np.asarray(points, dtype=np.float64), manhattan=manhattan)
        except (ValueError, RuntimeError):
            return None
        if not getattr(result, "ok", False) or result.polygon is None:
            return None
        return clean_polygon(result.polygon)

    return convert


def load_shape_codec(shape_ae: Any = None, device: str = "cpu") -> ShapeCodecLike:
    """A shape codec from an object (returned as is), a checkpoint path, or None (bundled)."""
    if shape_ae is not None and hasattr(shape_ae, "encode_polygons"):
        return shape_ae
    from .shape_codec import ShapeCodec

    path = Path(shape_ae) if shape_ae is not None else bundled_checkpoint("shape_ae.pt")
    return ShapeCodec.from_checkpoint(path)


class RoomPredictor:
    """Room-layer generation and zero-shot completion with a trained room diffusion model."""

    def __init__(
        self,
        model: RoomDiffusion,
        codec: ShapeCodecLike,
        manhattan: bool = True,
        default_steps: int = DEFAULT_SAMPLING_STEPS,
        to_polygon: ToPolygon | None = None,
        rho_steps: int = DEFAULT_RHO_STEPS,
        device: str | torch.device = "cpu",
        info: dict | None = None,
        clip_observed: bool = True,
        min_clipped_fraction: float = 0.25,
        resolve_overlaps: bool = True,
        separate_overlaps: bool = True,
        compact_layout: bool = True,
        connect_rooms: bool = True,
        snap_gaps: bool = True,
        min_edge_belief: float = DEFAULT_MIN_EDGE_BELIEF,
        align_rooms: bool = False,
        align_tolerance: float = ALIGN_TOLERANCE,
        min_push_fraction: float = DEFAULT_MIN_PUSH_FRACTION,
        guidance: LayoutGuidance | None = None,
        fill_notch_area: float = NOTCH_MAX_AREA,
        candidates: int = 1,
        calibration: CandidateCalibration | None = None,
        break_cycles: bool = True,
        generation_join_rule: str = GENERATION_JOIN_RULE,
    ) -> None:
        if int(codec.latent_dim) != model.latent_dim:
            raise InputError(
                f"shape autoencoder latent size {codec.latent_dim} does not match the room "
                f"model's {model.latent_dim}"
            )
        self.model = model.eval().to(device)
        self.codec = codec
        self.manhattan = manhattan
        self.default_steps = min(int(default_steps), model.num_steps)
        self.to_polygon = to_polygon or postprocess_to_polygon(manhattan)
        self.rho_steps = rho_steps
        self.device = torch.device(device)
        self.info = dict(info or {})
        #: Completion only: keep predicted geometry out of the space the input has observed
        #: (the polygons of the other observed and partial rooms). A post-processing step of
        #: ours, not the paper's; ``False`` gives the raw decoded rooms.
        self.clip_observed = clip_observed
        self.min_clipped_fraction = min_clipped_fraction
        #: Ours, not the paper's: rooms of a completion (or a generated scene) never overlap. The
        #: completed partial rooms are clipped against each other in input order, then each new
        #: room, smallest first, against everything placed before it (pieces under
        #: :attr:`min_clipped_fraction` of the room are dropped). The paper's own failure mode
        #: was slight overlap (1.9 %); ``False`` gives the raw decoded rooms.
        self.resolve_overlaps = resolve_overlaps
        #: Ours: before that clipping, push overlapping new rooms apart by translation
        #: (:func:`sgpredict.geometry.separate.separate_rooms`; the rooms of the input and the
        #: observed space stay where they are), so that clipping only removes what is left.
        #: Only with :attr:`resolve_overlaps`.
        self.separate_overlaps = separate_overlaps
        #: Ours: after pushing apart, close the gaps that leaves: new rooms are translated so
        #: that connected rooms share a wall and the layout packs
        #: (:func:`sgpredict.geometry.compact.compact_rooms`; input rooms stay fixed), then
        #: pushed apart once more before the clipping. Only with :attr:`separate_overlaps`.
        self.compact_layout = compact_layout
        #: Ours: every room of a result is reachable. When the sampled connections leave the
        #: room graph in pieces, the fewest that join it are added, through its hubs (largest
        #: degree sum), then rooms sharing a wall, then by the network's edge belief
        #: (:func:`sgpredict.rooms.connectivity.connect_components`); never between two
        #: observed rooms of a completion. ``False``: sampled edges only.
        self.connect_rooms = connect_rooms
        #: Ours: after clipping, walls of new rooms facing another room across a gap (up to
        #: :data:`sgpredict.geometry.compact.SNAP_GAP`) are moved out to meet it, and outer
        #: walls line up with a nearby facade (:func:`sgpredict.geometry.compact.snap_walls`;
        #: input rooms unchanged). Only with :attr:`compact_layout`.
        self.snap_gaps = snap_gaps
        #: Ours: a sampled connection is kept only when the network's belief in it
        #: (:attr:`SampleOutput.edge_scores`, averaged over the last reverse steps) is at least
        #: this (default 0.5: more likely than not); 0 keeps every sampled connection.
        #: Connections of the input always stay.
        self.min_edge_belief = min_edge_belief
        #: Ours: first of all, walls of decoded rooms that nearly coincide (within
        #: :attr:`align_tolerance` m) with a wall of another room, new or of the input, are
        #: moved onto one line (:func:`sgpredict.geometry.align.align_walls`; input rooms stay
        #: as they are): rooms decoded one by one leave slivers of void and thin overlaps
        #: between walls they should share. Off by default: it brings the re-decoded test
        #: split from FID 4.4 to 2.3 but does not help sampled layouts, whose overlaps are
        #: deeper than any wall offset (docs/results.md, "What the decoding costs").
        self.align_rooms = align_rooms
        self.align_tolerance = align_tolerance
        #: Ours: two new rooms are pushed apart only when they share more than this fraction
        #: of the smaller one's area; slighter overlaps are clipped (a push moves the whole
        #: room; 0, the default, pushes every overlap).
        self.min_push_fraction = min_push_fraction
        #: Ours: layout guidance inside the reverse chain (:mod:`sgpredict.rooms.guidance`):
        #: the network's clean estimate of the room centres is moved at every step so that
        #: room boxes stop overlapping (and believed connections close their gaps), and the
        #: network adapts the rest of the layout to it. None: the plain chain.
        self.guidance = guidance
        #: Ours, generation only: after the wall snapping, free regions of the layout's
        #: bounding box of up to this many m^2 (notches of the footprint, enclosed voids) are
        #: handed to the rooms around them, strip by strip
        #: (:func:`sgpredict.geometry.footprint.fill_notches`); 0 turns it off. Only with
        #: :attr:`snap_gaps`. Completion does not fill (not measured there).
        self.fill_notch_area = fill_notch_area
        #: Ours, generation only (best-of-K, :mod:`sgpredict.rooms.candidates`): each scene is
        #: sampled and cleaned up this many times and the candidate with the most compact
        #: footprint for its room count is kept. Costs ``candidates`` times the sampling and
        #: decoding. :meth:`from_checkpoint` sets it from the calibration file next to the
        #: checkpoint (1 without one).
        self.candidates = candidates
        #: Compactness quantiles per room count of this model's samples (count-neutral
        #: scoring); None: candidates are compared only with those of the first's room count.
        self.calibration = calibration
        #: Ours, generation only: the connections of a generated scene are the sampled ones
        #: reduced to their maximum-belief spanning forest (of every cycle the least believed
        #: connection is dropped, :func:`sgpredict.rooms.connectivity.spanning_forest`), then
        #: joined with :attr:`generation_join_rule`. The belief filter
        #: (:attr:`min_edge_belief`) then only decides which rooms the compaction pulls
        #: together. ``False``: the believed sampled connections, joined through hubs (the
        #: decoding before session 9). Completion keeps every believed connection.
        self.break_cycles = break_cycles
        #: Generation only: how pieces of the room graph are joined
        #: (:data:`sgpredict.rooms.connectivity.JOIN_RULES`; completion uses ``hubs``).
        self.generation_join_rule = generation_join_rule

    def use_guidance(self, on: bool = True, **settings: float) -> None:
        """Turn layout guidance on (:data:`sgpredict.rooms.guidance.DEFAULT_GUIDANCE`,
        overridden by ``settings``: the fields of :class:`LayoutGuidance`) or off."""
        if not on:
            self.guidance = None
            return
        unknown = set(settings) - set(LayoutGuidance.__dataclass_fields__) - {"decode"}
        if unknown:
            raise InputError(f"unknown guidance setting(s): {', '.join(sorted(unknown))}")
        cfg = {**DEFAULT_GUIDANCE, **settings}
        try:
            self.guidance = LayoutGuidance(self.codec.decode, **cfg)  # type: ignore[arg-type]
        except ValueError as exc:
            raise InputError(f"guidance: {exc}") from exc

    def set_raw(self, raw: bool = True) -> None:
        """Turn every clean-up step of ours off (``raw``) or back on: overlap resolution,
        separation, compaction, wall snapping, the edge-belief filter and the connectivity
        repair (with the cycle breaking of generation), and best-of-K generation
        (:attr:`candidates`). The paper's post-processing of each room's shape is kept."""
        self.resolve_overlaps = self.separate_overlaps = self.compact_layout = not raw
        self.snap_gaps = self.connect_rooms = self.break_cycles = not raw
        self.align_rooms = False  # off in both: not a default step (see :attr:`align_rooms`)
        self.min_edge_belief = 0.0 if raw else DEFAULT_MIN_EDGE_BELIEF
        # best-of-K scores cleaned layouts: raw samples are returned one per scene
        default_k = self.calibration.candidates if self.calibration is not None else 1
        self.candidates = 1 if raw else default_k

    # ------------------------------------------------------------------ loading / saving
    @classmethod
    def from_checkpoint(
        cls, path: str | Path | None = None, shape_ae: Any = None, device: str = "cpu"
    ) -> RoomPredictor:
        """Load a room model (default: the bundled ``checkpoints/rooms.pt``) and its shape
        autoencoder (a path, a codec object, or None for the bundled ``shape_ae.pt``)."""
        p = Path(path) if path is not None else bundled_checkpoint("rooms.pt")
        ckpt = load_checkpoint(p)
        cfg = ckpt.config
        if cfg.get("kind") != CHECKPOINT_KIND:
            raise InputError(f"{p}: not a room-layer checkpoint (kind {cfg.get('kind')!r})")
        model = model_from_config(cfg)
        try:
            model.load_state_dict(ckpt.state_dict)
        except RuntimeError as exc:
            raise InputError(f"{p}: weights do not fit the recorded configuration") from exc
        trained_with = cfg.get("shape_ae_sha256")
        if shape_ae is None:
            # the autoencoder it was trained with (by SHA-256, from the manifest next to it or
            # the bundled one), else shape_ae.pt next to it, else the bundled shape_ae.pt
            for folder in (p.parent, bundled_checkpoint_dir()) if trained_with else ():
                found = find_by_sha256(folder, str(trained_with))
                if found is not None:
                    shape_ae = found
                    break
            if shape_ae is None and (p.parent / "shape_ae.pt").is_file():
                shape_ae = p.parent / "shape_ae.pt"
        codec = load_shape_codec(shape_ae, device=device)
        ckpt_ae = getattr(getattr(codec, "checkpoint", None), "sha256", None)
        if trained_with and ckpt_ae and trained_with != ckpt_ae:
            raise InputError(
                f"{p}: the room model was trained with shape autoencoder {trained_with[:12]}..., "
                f"not {ckpt_ae[:12]}... (pass the matching --shape-ae)"
            )
        if cfg.get("code_mean") is not None:  # trained on standardised codes
            codec = NormalisedCodec(codec, cfg["code_mean"], float(cfg["code_scale"]))
        predictor = cls(
            model,
            codec,
            manhattan=bool(cfg.get("manhattan", True)),
            default_steps=int(cfg.get("default_steps", DEFAULT_SAMPLING_STEPS)),
            device=device,
            info={"checkpoint": str(p), "sha256": ckpt.sha256, **ckpt.meta},
        )
        calibration_file = p.parent / CALIBRATION_FILENAME
        if calibration_file.is_file():  # best-of-K generation, when made for this checkpoint
            verify_file(calibration_file)  # against the manifest, when it lists the file
            calibration = load_calibration(calibration_file)
            if calibration.checkpoint_sha256 == ckpt.sha256:
                predictor.calibration = calibration
                predictor.candidates = calibration.candidates
        return predictor

    @property
    def max_rooms(self) -> int:
        """N: the most rooms a scene may have."""
        return self.model.max_rooms

    # ------------------------------------------------------------------ public API
    def generate(
        self,
        num_scenes: int,
        seed: int = 0,
        steps: int | None = None,
        batch_size: int = 64,
        candidates: int | None = None,
    ) -> list[SceneGraph]:
        """``num_scenes`` unconditioned room layouts (rooms + connections), centred at 0.

        ``candidates`` (default :attr:`candidates`): layouts sampled and cleaned up per scene,
        of which the one with the most compact footprint for its room count is returned
        (:mod:`sgpredict.rooms.candidates`); 1 returns every sample as it comes."""
        steps = self._steps(steps)
        k_cand = int(self.candidates if candidates is None else candidates)
        if k_cand < 1:
            raise InputError(f"candidates must be at least 1, got {k_cand}")
        gen = torch.Generator().manual_seed(int(seed))
        scenes: list[SceneGraph] = []
        for start in range(0, num_scenes, batch_size):
            b = min(batch_size, num_scenes - start)
            t0 = time.perf_counter()
            out = self.model.sample(
                b * k_cand, steps=steps, generator=gen, device=self.device, guidance=self.guidance
            )  # sample j * b + i: candidate j of scene start + i
            sample_s = time.perf_counter() - t0
            for i in range(b):
                tried = [
                    self.decode_generated(out, j * b + i, steps, seed, start + i, sample_s / b)
                    for j in range(k_cand)
                ]
                scenes.append(self._pick(tried))
        return scenes

    def _pick(self, tried: list[SceneGraph]) -> SceneGraph:
        """The best of the candidate layouts ``tried`` of one scene
        (:func:`sgpredict.rooms.candidates.candidate_scores`; the first on ties)."""
        if len(tried) == 1:
            return tried[0]
        layouts = [[np.asarray(r.polygon, dtype=np.float64) for r in s.rooms] for s in tried]
        scores, comp, rule = candidate_scores(layouts, self.calibration)
        best = max(range(len(tried)), key=lambda j: (scores[j], comp[j], -j))
        chosen = tried[best]
        meta = dict(chosen.metadata)
        info = dict(meta.get("room_predictor", {}))
        info["candidates"] = {
            "count": len(tried),
            "chosen": best,
            "rule": rule,
            "score": [round(float(x), 4) for x in scores],
            "compactness": [round(float(x), 4) for x in comp],
        }
        meta["room_predictor"] = info
        return chosen.model_copy(update={"metadata": meta})

    def decode_generated(
        self,
        out: SampleOutput,
        k: int,
        steps: int,
        seed: int = 0,
        index: int = 0,
        seconds: float = 0.0,
    ) -> SceneGraph:
        """The scene graph of unconditioned sample ``k`` of ``out`` (rooms + connections),
        with this predictor's clean-up settings; the other arguments go to the metadata."""
        # resolve_overlaps: rooms placed smallest first, each clipped by those before it
        space = shapely.Polygon() if self.resolve_overlaps else None
        edges = self._sampled_edges(out, k)  # (N, N)
        rooms, slot_room, dropped = self._decode_free(
            out, k, np.zeros(2), set(), observed_space=space, edges=edges
        )
        self._snap(rooms, fixed=[False] * len(rooms), fill=True)
        rule = DEFAULT_JOIN_RULE
        if self.break_cycles:
            # the output graph: every sampled connection between the decoded rooms, cycles
            # broken by belief (N, N)
            slots = np.asarray(sorted(slot_room), dtype=np.int64)
            sub = np.ix_(slots, slots)
            edges = np.zeros_like(edges)
            edges[sub] = spanning_forest(
                out.edges[k].cpu().numpy()[sub], out.edge_scores[k].cpu().numpy()[sub]
            )
            rule = self.generation_join_rule
        conns = self._edges_between(edges, slot_room, set())
        conns += self._connecting_edges(out, k, rooms, conns, slot_room, rule=rule)
        return SceneGraph(
            rooms=rooms,
            connections=conns,
            metadata={"room_predictor": self._meta(steps, seed, index, dropped, seconds)},
        )

    def complete(
        self,
        scene: SceneGraph,
        num_samples: int = 1,
        seed: int = 0,
        steps: int | None = None,
        batch_size: int = 64,
    ) -> list[SceneGraph]:
        """``num_samples`` completions of the room layer of ``scene`` (see module docstring)."""
        if len(scene.rooms) > self.max_rooms:
            raise InputError(
                f"scene has {len(scene.rooms)} rooms; the room model handles at most "
                f"{self.max_rooms}"
            )
        steps = self._steps(steps)
        gen = torch.Generator().manual_seed(int(seed))
        prepared = self._prepare_condition(scene)
        results: list[SceneGraph] = []
        for start in range(0, num_samples, batch_size):
            b = min(batch_size, num_samples - start)
            cond = prepared.condition(b, self)
            t0 = time.perf_counter()
            out = self.model.sample(
                b, steps=steps, generator=gen, condition=cond, device=self.device,
                guidance=self.guidance,
            )  # fmt: skip
            sample_s = time.perf_counter() - t0
            for k in range(b):
                results.append(self._decode_completion(scene, prepared, out, k, steps, seed,
                                                       start + k, sample_s / b))  # fmt: skip
        return results

    def complete_many(
        self,
        scenes: list[SceneGraph],
        seed: int = 0,
        steps: int | None = None,
        batch_size: int = 64,
    ) -> list[SceneGraph]:
        """One completion of each of ``scenes``, several scenes per batch (evaluation runs).

        Same guarantees as :meth:`complete`; the samples differ from ``complete(scene,
        seed=seed)`` because the random streams are shared across the batch.
        """
        for i, scene in enumerate(scenes):
            if len(scene.rooms) > self.max_rooms:
                raise InputError(
                    f"scene {i} has {len(scene.rooms)} rooms; the room model handles at most "
                    f"{self.max_rooms}"
                )
        steps = self._steps(steps)
        gen = torch.Generator().manual_seed(int(seed))
        results: list[SceneGraph] = []
        for start in range(0, len(scenes), batch_size):
            chunk = scenes[start : start + batch_size]
            preps = [self._prepare_condition(sc) for sc in chunk]
            cond = Condition.concat([p.condition(1, self) for p in preps])
            t0 = time.perf_counter()
            out = self.model.sample(
                len(chunk), steps=steps, generator=gen, condition=cond, device=self.device,
                guidance=self.guidance,
            )  # fmt: skip
            per = (time.perf_counter() - t0) / len(chunk)
            for k, (sc, prep) in enumerate(zip(chunk, preps, strict=True)):
                results.append(self._decode_completion(sc, prep, out, k, steps, seed, 0, per))
        return results

    # ------------------------------------------------------------------ internals
    def _steps(self, steps: int | None) -> int:
        n = self.default_steps if steps is None else int(steps)
        if not 1 <= n <= self.model.num_steps:
            raise InputError(f"steps must be in 1..{self.model.num_steps}, got {n}")
        return n

    def _meta(self, steps: int, seed: int, index: int, dropped: list, seconds: float) -> dict:
        return {
            "variant": self.model.variant.name,
            "steps": steps,
            "seed": seed,
            "sample": index,
            "dropped": dropped,
            "sampling_seconds_per_scene": round(seconds, 4),
            "checkpoint_sha256": self.info.get("sha256"),
        }

    def _decode_points(self, out: SampleOutput, k: int, slots: list[int], origin: np.ndarray):
        """Decoded boundary points (len(slots), P, 2) of sample k's slots, scene frame (m)."""
        if not slots:
            return np.zeros((0, 0, 2))
        geom = out.geometry[k, slots].float().cpu()  # (M, G)
        pts = self.codec.decode(geom[:, 2:]).detach().cpu().numpy()  # (M, P, 2)
        centres = geom[:, :2].numpy() * CENTRE_SCALE + origin[None, :]  # (M, 2)
        return pts + centres[:, None, :]

    def _decode_free(
        self,
        out: SampleOutput,
        k: int,
        origin: np.ndarray,
        taken_ids: set[str],
        skip_slots: set[int] | None = None,
        observed_space=None,
        context: dict[int, np.ndarray] | None = None,
        edges: np.ndarray | None = None,
        known: np.ndarray | None = None,
    ) -> tuple[list[Room], dict[int, str], list[dict]]:
        """New rooms from the non-empty free slots of sample ``k``, their slot -> id map and
        the slots dropped. With ``observed_space`` (a shapely geometry) each new room is
        clipped to lie outside it (see :meth:`_clip`); ``context`` maps the slots of rooms
        already placed (a completion's input rooms) to their polygons, fixed when compacting.
        ``edges`` (N, N), the sample's connections, gets the ones added to join the rooms into
        one graph before compacting (in place; default: :meth:`_sampled_edges`); ``known``
        (N, N) bool marks slot pairs whose edge the input fixes, which are never added."""
        if edges is None:
            edges = self._sampled_edges(out, k)
        skip = skip_slots or set()
        labels = out.labels[k].tolist()
        slots = [i for i in range(self.max_rooms) if i not in skip and labels[i] != EMPTY_LABEL]
        points = self._decode_points(out, k, slots, origin)
        rooms: list[Room] = []
        slot_room: dict[int, str] = {}
        dropped: list[dict] = []
        counter = 0
        decoded = []
        for j, i in enumerate(slots):
            poly = self.to_polygon(points[j])
            label = label_name(labels[i])
            if poly is None:
                dropped.append({"slot": i, "label": label, "reason": "post-processing failed"})
                continue
            decoded.append((i, label, poly))
        if self.align_rooms and decoded:
            anchors = list((context or {}).values())
            aligned = align_walls(
                anchors + [poly for _, _, poly in decoded],
                fixed=[True] * len(anchors) + [False] * len(decoded),
                tolerance=self.align_tolerance,
            )[len(anchors) :]
            decoded = [(i, label, p) for (i, label, _), p in zip(decoded, aligned, strict=True)]
        incremental = observed_space is not None and self.resolve_overlaps
        if incremental and self.separate_overlaps and decoded:
            obstacles = None if observed_space.is_empty else observed_space
            moved, _ = separate_rooms(
                [poly for _, _, poly in decoded],
                obstacles=obstacles,
                min_push_fraction=self.min_push_fraction,
            )
            if self.compact_layout:
                moved = self._compact(
                    out, k, [i for i, _, _ in decoded], moved, context or {}, edges, known
                )
                moved, _ = separate_rooms(
                    moved, obstacles=obstacles, min_push_fraction=self.min_push_fraction
                )
            decoded = [(i, label, poly) for (i, label, _), poly in zip(decoded, moved, strict=True)]
        if incremental:  # smallest first: a larger room gives way to the smaller ones inside it
            decoded.sort(key=lambda item: float(to_shapely(item[2]).buffer(0).area))
        for i, label, poly in decoded:
            if observed_space is not None:
                poly = self._clip(poly, observed_space)
                if poly is None:
                    dropped.append({"slot": i, "label": label, "reason": "inside observed space"})
                    continue
                if incremental:
                    observed_space = observed_space.union(to_shapely(poly).buffer(0))
            while f"pred_{counter}" in taken_ids:
                counter += 1
            rid = f"pred_{counter}"
            taken_ids.add(rid)
            rooms.append(
                Room(
                    id=rid,
                    label=label,
                    polygon=[tuple(map(float, p)) for p in poly],
                    status="predicted",
                )  # fmt: skip
            )
            slot_room[i] = rid
        return rooms, slot_room, dropped

    def _compact(
        self,
        out: SampleOutput,
        k: int,
        slots: list[int],
        polygons: list[np.ndarray],
        context: dict[int, np.ndarray],
        edges: np.ndarray,
        known: np.ndarray | None = None,
    ) -> list[np.ndarray]:
        """``polygons`` (those of ``slots``) translated by :func:`compact_rooms`, with the
        connections ``edges`` (N, N) among them and to the ``context`` rooms (which stay
        fixed). With :attr:`connect_rooms` the connections that join the graph are added to
        ``edges`` first, so that compaction pulls those rooms together too."""
        order = list(slots) + sorted(context)
        every = list(polygons) + [context[i] for i in sorted(context)]
        pairs = [
            (a, b)
            for a in range(len(order))
            for b in range(a + 1, len(order))
            if edges[order[a], order[b]]
        ]
        if self.connect_rooms:
            geoms = [to_shapely(p).buffer(0) for p in every]
            scores = out.edge_scores[k].cpu().numpy()[np.ix_(order, order)]
            touching = touching_pairs(geoms, DOOR_WIDTH)
            allowed = None if known is None else ~known[np.ix_(order, order)]
            for a, b in connect_components(len(order), pairs, scores, touching, allowed):
                pairs.append((a, b))
                edges[order[a], order[b]] = edges[order[b], order[a]] = 1
        fixed = [False] * len(slots) + [True] * len(context)
        return compact_rooms(every, pairs, fixed=fixed)[: len(slots)]

    def _clip(self, polygon: np.ndarray, space) -> np.ndarray | None:
        """``polygon`` minus the observed ``space`` (largest piece), or None when less than
        :attr:`min_clipped_fraction` of it (or under 0.5 m^2) is left."""
        geom = to_shapely(polygon).buffer(0)
        if geom.is_empty or geom.area <= 0:
            return None
        if not geom.intersects(space):
            return polygon
        rest = clean_polygon(hole_free_piece(geom.difference(space)))
        if rest is None:
            return None
        area = float(to_shapely(rest).area)
        if area < max(0.5, self.min_clipped_fraction * geom.area):
            return None
        return rest

    def _sampled_edges(self, out: SampleOutput, k: int) -> np.ndarray:
        """Sample ``k``'s connections (N, N) int, those under :attr:`min_edge_belief` removed."""
        edges = out.edges[k].cpu().numpy().copy()
        if self.min_edge_belief > 0:
            edges[out.edge_scores[k].cpu().numpy() < self.min_edge_belief] = 0
        return edges

    def _snap(self, rooms: list[Room], fixed: list[bool], fill: bool = False) -> None:
        """Close narrow gaps between ``rooms`` in place (see :attr:`snap_gaps`); with ``fill``
        (generation) also the notches of the footprint (:attr:`fill_notch_area`)."""
        if not (self.snap_gaps and self.compact_layout and self.separate_overlaps):
            return
        if not self.resolve_overlaps or len(rooms) < 2:
            return
        polys = snap_walls([np.asarray(r.polygon, dtype=np.float64) for r in rooms], fixed=fixed)
        if fill and self.fill_notch_area > 0:
            polys = fill_notches(polys, fixed=fixed, max_area=self.fill_notch_area)
        for room, poly, keep in zip(rooms, polys, fixed, strict=True):
            if not keep:
                room.polygon = [tuple(map(float, p)) for p in poly]

    def _connecting_edges(
        self,
        out: SampleOutput,
        k: int,
        rooms: list[Room],
        conns: list[Connection],
        slot_room: dict[int, str],
        known: np.ndarray | None = None,
        rule: str = DEFAULT_JOIN_RULE,
    ) -> list[Connection]:
        """With :attr:`connect_rooms`: the predicted connections that make the final room
        graph (``rooms``, ``conns``) connected, chosen by join ``rule`` from the rooms'
        degrees, shared walls and the network's edge belief of sample ``k`` (see
        :mod:`sgpredict.rooms.connectivity`); slot pairs marked in ``known`` (N, N) bool are
        never added."""
        if not self.connect_rooms or len(rooms) < 2:
            return []
        index = {r.id: i for i, r in enumerate(rooms)}
        slot_of = {rid: slot for slot, rid in slot_room.items()}
        pairs = [
            (index[c.source], index[c.target])
            for c in conns
            if c.source in index and c.target in index
        ]
        n = len(rooms)
        scores = np.zeros((n, n))
        allowed = np.ones((n, n), dtype=bool)
        raw = out.edge_scores[k].cpu().numpy()
        for a, ra in enumerate(rooms):
            for b, rb in enumerate(rooms):
                if ra.id in slot_of and rb.id in slot_of:
                    sa, sb = slot_of[ra.id], slot_of[rb.id]
                    scores[a, b] = raw[sa, sb]
                    allowed[a, b] = known is None or not known[sa, sb]
        geoms = [to_shapely(np.asarray(r.polygon, dtype=np.float64)).buffer(0) for r in rooms]
        touching = touching_pairs(geoms, DOOR_WIDTH)
        added = connect_components(n, pairs, scores, touching, allowed, rule=rule)
        return [
            Connection(source=rooms[a].id, target=rooms[b].id, status="predicted") for a, b in added
        ]

    def _edges_between(
        self, edges: np.ndarray, slot_room: dict[int, str], existing: set[frozenset]
    ) -> list[Connection]:
        """Connections (N, N) ``edges`` between the rooms of ``slot_room``, except ``existing``."""
        conns = []
        slots = sorted(slot_room)
        for a in range(len(slots)):
            for b in range(a + 1, len(slots)):
                i, j = slots[a], slots[b]
                key = frozenset((slot_room[i], slot_room[j]))
                if edges[i, j] and key not in existing:
                    existing.add(key)
                    conns.append(
                        Connection(source=slot_room[i], target=slot_room[j], status="predicted")
                    )
        return conns

    def _prepare_condition(self, scene: SceneGraph) -> _Prepared:
        rooms = list(scene.rooms)
        seen = [
            np.asarray(r.polygon, dtype=np.float64) for r in rooms
        ]  # observed: full outline; partial: the seen part
        origin = scene_origin(seen)
        N = self.max_rooms
        G = self.model.geometry_dim
        status = ["free"] * N
        labels0 = torch.full((N,), EMPTY_LABEL, dtype=torch.long)
        known_labels = torch.zeros(N, dtype=torch.bool)
        geometry0 = torch.zeros(N, G)
        local = [p - origin[None, :] for p in seen]
        if rooms:
            codes, centres = self.codec.encode_polygons(local)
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
        return _Prepared(
            origin=origin,
            status=status,
            labels0=labels0,
            known_labels=known_labels,
            geometry0=geometry0,
            known_edges=known_edges,
            edges0=edges0,
            observed_local={i: local[i] for i in range(len(rooms)) if status[i] == "partial"},
        )

    def _decode_completion(
        self,
        scene: SceneGraph,
        prep: _Prepared,
        out: SampleOutput,
        k: int,
        steps: int,
        seed: int,
        index: int,
        seconds: float,
    ) -> SceneGraph:
        n_in = len(scene.rooms)
        input_slots = set(range(n_in))
        taken = {r.id for r in scene.rooms} | {o.id for o in scene.objects}
        rooms: list[Room] = []
        slot_room: dict[int, str] = {}
        dropped: list[dict] = []
        partial_slots = [i for i in range(n_in) if prep.status[i] == "partial"]
        partial_points = self._decode_points(out, k, partial_slots, prep.origin)
        partial_pts = {i: partial_points[j] for j, i in enumerate(partial_slots)}
        seen_geoms = [to_shapely(np.asarray(r.polygon, dtype=np.float64)).buffer(0)
                      for r in scene.rooms]  # fmt: skip
        observed_space = (
            shapely.union_all(seen_geoms) if (self.clip_observed and seen_geoms) else None
        )
        for i, r in enumerate(scene.rooms):
            label = r.label
            if label is None:
                scores = out.label_scores[k, i, : NUM_LABEL_CLASSES - 1]  # no "empty"
                label = label_name(int(scores.argmax()))
            if prep.status[i] == "observed":
                room = r.model_copy(deep=True)
                room.label = label
            else:
                seen = np.asarray(r.polygon, dtype=np.float64)
                poly = self.to_polygon(partial_pts[i])
                if poly is None:
                    dropped.append({"slot": i, "room": r.id, "reason": "kept the seen polygon"})
                merged = covering_union(poly, seen)
                if self.clip_observed:
                    others = [g for j, g in enumerate(seen_geoms) if j != i]
                    if self.resolve_overlaps:
                        others += [to_shapely(np.asarray(q.polygon)).buffer(0) for q in rooms]
                    if others:
                        merged = _grow_within(merged, seen, shapely.union_all(others))
                room = r.model_copy(deep=True)
                room.label = label
                room.polygon = [tuple(map(float, p)) for p in merged]
                room.status = "predicted"
                room.observed_polygon = [tuple(map(float, p)) for p in r.polygon]
            rooms.append(room)
            slot_room[i] = r.id
        if observed_space is not None and self.resolve_overlaps:
            observed_space = shapely.union_all(
                [to_shapely(np.asarray(q.polygon)).buffer(0) for q in rooms]
            )
        context = {i: np.asarray(rooms[i].polygon, dtype=np.float64) for i in range(n_in)}
        # (N, N) slot pairs whose edge the input fixes (two observed rooms): never added
        known = symmetric_from_upper(prep.known_edges[None], self.max_rooms)[0].numpy()
        edges = self._sampled_edges(out, k)  # (N, N)
        new_rooms, new_slots, new_dropped = self._decode_free(
            out,
            k,
            prep.origin,
            taken,
            skip_slots=input_slots,
            observed_space=observed_space,
            context=context,
            edges=edges,
            known=known,
        )
        dropped.extend(new_dropped)
        slot_room.update(new_slots)
        rooms.extend(new_rooms)
        existing = {frozenset((c.source, c.target)) for c in scene.connections}
        conns = [c.model_copy(deep=True) for c in scene.connections]
        self._snap(rooms, fixed=[i < n_in for i in range(len(rooms))])
        conns.extend(self._edges_between(edges, slot_room, existing))
        conns.extend(self._connecting_edges(out, k, rooms, conns, slot_room, known))
        metadata = dict(scene.metadata)
        metadata["room_predictor"] = self._meta(steps, seed, index, dropped, seconds)
        return SceneGraph(
            format=scene.format,
            version=scene.version,
            building=scene.building.model_copy(deep=True),
            rooms=rooms,
            connections=conns,
            objects=[o.model_copy(deep=True) for o in scene.objects],
            metadata=metadata,
        )


def _grow_within(merged: np.ndarray, seen: np.ndarray, others) -> np.ndarray:
    """The completed outline of a partial room, kept out of ``others`` (the other rooms).

    ``merged`` (covering ``seen``) minus ``others``; of its pieces the one that holds most of
    the seen part, cut free of holes (a room cannot enclose another), united with ``seen``.
    Falls back to the seen polygon when that union is not one simple polygon.
    """
    seen_geom = to_shapely(np.asarray(seen, dtype=np.float64)).buffer(0)
    rest = to_shapely(np.asarray(merged, dtype=np.float64)).buffer(0).difference(others)
    pieces = list(getattr(rest, "geoms", [rest]))
    pieces = [g for g in pieces if g.geom_type == "Polygon" and g.area > 0]
    fallback = clean_polygon(np.asarray(seen, dtype=np.float64))
    fallback = np.asarray(seen, dtype=np.float64) if fallback is None else fallback
    if not pieces:
        return fallback
    best = max(pieces, key=lambda g: g.intersection(seen_geom).area)
    grown = hole_free_piece(best).union(seen_geom)
    if grown.geom_type != "Polygon" or grown.interiors:
        return fallback
    ring = clean_polygon(grown)
    if ring is None:
        return fallback
    if to_shapely(ring).buffer(1e-9).intersection(seen_geom).area < (1 - 1e-6) * seen_geom.area:
        return fallback
    return ring


class _Prepared:
    """The conditioning of one input scene, before it is repeated over a batch."""

    def __init__(self, **fields: Any) -> None:
        self.__dict__.update(fields)

    def condition(self, batch: int, predictor: RoomPredictor) -> Condition:
        def rep(x: torch.Tensor) -> torch.Tensor:
            return x[None].expand(batch, *x.shape).clone()

        status = self.status
        known_rooms = torch.tensor([s == "observed" for s in status])
        partial_rooms = torch.tensor([s == "partial" for s in status])
        rho = None
        if self.observed_local:
            rho = UnionOperator(
                predictor.codec, [dict(self.observed_local) for _ in range(batch)],
                predictor.to_polygon,
            )  # fmt: skip
        return Condition(
            known_rooms=rep(known_rooms),
            partial_rooms=rep(partial_rooms),
            known_labels=rep(self.known_labels),
            labels0=rep(self.labels0),
            geometry0=rep(self.geometry0),
            known_edges=rep(self.known_edges),
            edges0=rep(self.edges0),
            rho=rho,
            rho_steps=predictor.rho_steps,
        )


# ---------------------------------------------------------------------- model configs
def model_config(model: RoomDiffusion, **extra: Any) -> dict[str, Any]:
    """The JSON-like config that rebuilds ``model`` (stored in checkpoints)."""
    net = model.net.cfg.to_dict()
    for key in ("node_in", "edge_in", "node_out", "edge_out"):
        net.pop(key)
    return {
        "kind": CHECKPOINT_KIND,
        "variant": model.variant.name,
        "latent_dim": model.latent_dim,
        "max_rooms": model.max_rooms,
        "num_steps": model.num_steps,
        "padding_geometry_weight": model.padding_geometry_weight,
        "x0_loss_weight": model.x0_loss_weight,
        "geometry_target": model.geometry_target,
        "geometry_snr_clip": list(model.geometry_snr_clip),
        "pairwise_geometry": model.pairwise_geometry,
        "centre_loss_weight": model.centre_loss_weight,
        "net": net,
        **extra,
    }


def model_from_config(cfg: dict[str, Any]) -> RoomDiffusion:
    """A freshly initialised :class:`RoomDiffusion` from :func:`model_config` output."""
    return RoomDiffusion(
        get_variant(str(cfg["variant"])),
        latent_dim=int(cfg["latent_dim"]),
        max_rooms=int(cfg.get("max_rooms", MAX_ROOMS)),
        num_steps=int(cfg.get("num_steps", 1000)),
        net=dict(cfg.get("net") or {}),
        padding_geometry_weight=float(cfg.get("padding_geometry_weight", 1.0)),
        x0_loss_weight=float(cfg.get("x0_loss_weight", 0.0)),
        geometry_target=str(cfg.get("geometry_target", "eps")),
        geometry_snr_clip=tuple(cfg.get("geometry_snr_clip", (1.0, 5.0))),
        pairwise_geometry=bool(cfg.get("pairwise_geometry", False)),
        centre_loss_weight=float(cfg.get("centre_loss_weight", 1.0)),
    )


def save_room_checkpoint(
    path: str | Path, model: RoomDiffusion, meta: dict | None = None, **extra: Any
) -> str:
    """Write a room-model checkpoint (weights + config + provenance); returns its SHA-256."""
    return save_checkpoint(path, model.state_dict(), model_config(model, **extra), meta)
