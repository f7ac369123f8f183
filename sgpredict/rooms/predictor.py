"""RoomPredictor: generate or complete the room layer of a scene graph.

The predictor wraps a trained :class:`~sgpredict.rooms.model.RoomDiffusion` and the shape
autoencoder. It

* encodes the rooms of an input scene to conditioning slots
  (:func:`sgpredict.rooms.conditioning.prepare_condition`), in the frame the model was
  trained in: an input with a partly seen room centred on its seen outlines or on its
  reference footprint (:data:`sgpredict.rooms.conditioning.FRAMES`),
* samples the reverse diffusion, several samples or scenes in one batch (optionally with
  layout guidance, :mod:`sgpredict.rooms.guidance`),
* decodes each non-empty slot back to a room and the sampled edges to connections
  (:class:`sgpredict.rooms.decoding.SlotDecoder`),
* cleans the layout up with a list of named steps (:mod:`sgpredict.rooms.cleanup`): the
  ``completion`` preset for :meth:`RoomPredictor.complete`, ``generation`` for
  :meth:`RoomPredictor.generate`, or the paper's ``raw`` decoding,
* keeps one of K candidates (:mod:`sgpredict.rooms.candidates`): in generation the most
  compact cleaned-up layout, in completion the sample whose footprint agrees best with a
  reference footprint (:attr:`RoomPredictor.reference`; the pipeline gives the nearest
  training layout), else the sample of median room count,
* in completion, bounds the new rooms by that reference footprint
  (:attr:`RoomPredictor.footprint_prior`, :data:`FOOTPRINT_PRIORS`): the guidance pulls the
  new and partly seen rooms into it (``guide``), and the clean-up can keep the new rooms
  inside it (``bound``).

Completion conditioning (:data:`sgpredict.rooms.conditioning.CONDITIONINGS`): ``zero-shot``
is the paper's replacement of the known parts at every reverse step; ``observation`` (a
conditional model, ``RoomDiffusion(observation=True)``) also tells the network what is known
(:func:`sgpredict.rooms.observation.observe_scene`; a model with reference inputs also the
retrieved layout of an input with a frontier, from :attr:`RoomPredictor.reference`'s
``reference_layout``), with classifier-free guidance scale ``cfg_scale``, and keeps the
replacement, except for a partly seen room's centre, which it leaves to the network
(zero-shot pins it to the seen part's centre, as the paper does); rho runs in the last
:data:`~sgpredict.rooms.conditioning.OBSERVATION_RHO_STEPS` steps of the 1,000-step chain
instead of the paper's 10. The default is ``observation`` for a conditional checkpoint and
``zero-shot`` for an unconditional one; asking an unconditional model for ``observation`` is
an :class:`~sgpredict.errors.InputError`. Generation is the same either way (no observation:
the all-zero "nothing known" one).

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
* with a :class:`~sgpredict.rooms.cleanup.Clip` step (every preset) predicted geometry is
  kept out of the space the input has seen.

Input rooms never move or change.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import shapely.affinity
import torch
from shapely.geometry.base import BaseGeometry

from ..checkpoints import verify_file
from ..errors import InputError
from ..geometry.postprocess import PostprocessSettings
from ..schema import SceneGraph
from . import cleanup as cleanup_steps
from .candidates import (
    COMPLETION_CANDIDATES,
    SELECTIONS,
    CandidateCalibration,
    FootprintReference,
    footprint_agreement_candidate,
    load_calibration,
    median_count_candidate,
    pick_candidate,
)
from .candidates import FILENAME as CALIBRATION_FILENAME
from .checkpoint import DEFAULT_SAMPLING_STEPS, load_room_model
from .conditioning import (
    DEFAULT_RHO_STEPS,
    FRAMES,
    OBSERVATION_RHO_STEPS,
    OBSERVATION_STEPS,
    Condition,
    Prepared,
    conditioning_meta,
    frame_origin,
    has_frontier,
    prepare_condition,
    resolve_conditioning,
)
from .decoding import SlotDecoder, ToPolygon, postprocess_to_polygon
from .encoding import EMPTY_LABEL, ShapeCodecLike
from .guidance import DEFAULT_GUIDANCE, LayoutGuidance, RegionField
from .model import RoomDiffusion, SampleOutput
from .observation import Observation, ReferenceLayout, observe_scene

#: The footprint priors of a completion (:attr:`RoomPredictor.footprint_prior`).
FOOTPRINT_PRIORS: tuple[str, ...] = ("guide", "bound", "off")
#: The default prior: ``guide``. On the 500 masked validation inputs, against ``off``, it
#: brings the completed partly seen rooms nearer the truth (partial-room IoU 0.594 -> 0.618,
#: footprint IoU 0.473 -> 0.482) at no cost in realism (FID 6.13 -> 6.14); ``bound`` brings
#: the footprint nearer still (0.538) at a large one (FID 10.25); docs/results.md.
DEFAULT_FOOTPRINT_PRIOR = "guide"

#: Clean-up ``default``: the ``completion`` preset for completion, ``generation`` for
#: generation; any other preset name or list of steps is used for both.
DEFAULT_CLEANUP = "default"


def trained_frame(meta: dict) -> str:
    """The completion frame (:data:`~sgpredict.rooms.conditioning.FRAMES`) of a room model
    whose checkpoint metadata is ``meta``: ``reference`` for one trained with examples centred
    on an estimate of the building's centre (``[masking] frame = "estimate"``,
    :mod:`sgpredict.rooms.data`) or on their retrieved footprint (``[masking] reference`` >
    0), ``seen`` otherwise."""
    masking = (meta.get("config") or {}).get("masking") or {}
    told = float(masking.get("reference") or 0.0) > 0
    return "reference" if masking.get("frame") == "estimate" or told else "seen"


class RoomPredictor:
    """Room-layer generation and zero-shot completion with a trained room diffusion model.

    ``cleanup``: a preset name of :data:`sgpredict.rooms.cleanup.PRESETS`, a list of steps,
    or ``default``. ``candidates``: layouts sampled and cleaned up per generated scene, of
    which the one with the most compact footprint for its room count is kept (best-of-K,
    ranked with ``calibration``: compactness quantiles per room count of this model's samples;
    None compares only candidates of the first's room count).
    """

    def __init__(
        self,
        model: RoomDiffusion,
        codec: ShapeCodecLike,
        manhattan: bool = True,
        default_steps: int = DEFAULT_SAMPLING_STEPS,
        to_polygon: ToPolygon | None = None,
        rho_steps: int | None = None,
        device: str | torch.device = "cpu",
        info: dict | None = None,
        cleanup: cleanup_steps.Cleanup = DEFAULT_CLEANUP,
        guidance: LayoutGuidance | None = None,
        candidates: int = 1,
        calibration: CandidateCalibration | None = None,
        conditioning: str | None = None,
        cfg_scale: float = 1.0,
    ) -> None:
        if int(codec.latent_dim) != model.latent_dim:
            raise InputError(
                f"shape autoencoder latent size {codec.latent_dim} does not match the room "
                f"model's {model.latent_dim}"
            )
        self.model = model.eval().to(device)
        self.codec = codec
        self.default_steps = min(int(default_steps), model.num_steps)
        #: The polygonisation of the returned rooms (``to_polygon``, default the project's
        #: post-processing) and of the union steps (rho; default the quick post-processing,
        #: :meth:`~sgpredict.geometry.postprocess.PostprocessSettings.quick`): see
        #: :meth:`set_manhattan`. A ``to_polygon`` given here serves both.
        self.to_polygon: ToPolygon
        self.union_polygon: ToPolygon
        self.set_manhattan(manhattan)
        if to_polygon is not None:
            self.to_polygon = self.union_polygon = to_polygon
        #: rho steps of completion (None: the conditioning's own, :attr:`rho_steps`).
        self.rho_steps_override = rho_steps
        #: Pin partial rooms' centres to their seen part between the rho steps (None: the
        #: conditioning's own, :meth:`condition_of`).
        self.pin_partial_centres: bool | None = None
        self.device = torch.device(device)
        self.info = dict(info or {})
        #: Layout guidance inside the reverse chain (ours, :mod:`sgpredict.rooms.guidance`):
        #: the network's clean estimate of the room centres is moved at every step so that
        #: room boxes stop overlapping, and the network adapts the rest of the layout to it.
        #: None: the plain chain.
        self.guidance = guidance
        self.candidates = candidates
        #: Best-of-K for completion (:mod:`sgpredict.rooms.candidates`): the rule that
        #: chooses among the candidates (``footprint`` or ``count``); the reference footprint
        #: the ``footprint`` rule compares with (without one, ``count`` is used); candidates
        #: sampled per returned completion (None: :data:`~sgpredict.rooms.candidates.
        #: COMPLETION_CANDIDATES`, 1: every sample).
        self.selection = "footprint"
        self.reference: FootprintReference | None = None
        #: The frame of a completion with a frontier (:data:`~sgpredict.rooms.conditioning.
        #: FRAMES`): ``reference`` centres it on its reference footprint (needs
        #: :attr:`reference`), ``seen`` on its seen outlines. :meth:`from_checkpoint` sets the
        #: frame the model was trained in (:func:`trained_frame`).
        self.frame = "seen"
        #: The footprint prior of a completion (ours, :data:`FOOTPRINT_PRIORS`): ``guide``,
        #: the guidance's region term pulls the new and partly seen rooms into the reference
        #: footprint; ``bound``, the clean-up steps that read
        #: :attr:`cleanup_steps.Layout.reference` also keep the new rooms inside it; ``off``
        #: leaves the reference to the frame and the selection.
        self.footprint_prior = DEFAULT_FOOTPRINT_PRIOR
        self.completion_candidates: int | None = None
        self.calibration = calibration
        self.completion_steps: tuple[cleanup_steps.Step, ...] = ()
        self.generation_steps: tuple[cleanup_steps.Step, ...] = ()
        self.set_cleanup(cleanup)
        self.conditioning = "zero-shot"
        self.cfg_scale = 1.0
        self.set_conditioning(conditioning, cfg_scale)

    def set_manhattan(self, manhattan: bool) -> None:
        """Post-process decoded rooms for Manhattan data (axis-aligned projection) or not: the
        returned rooms with the full pipeline, the union steps with the quick one."""
        self.manhattan = manhattan
        self.to_polygon = postprocess_to_polygon(manhattan)
        self.union_polygon = postprocess_to_polygon(manhattan, PostprocessSettings.quick())

    def set_conditioning(self, conditioning: str | None = None, cfg_scale: float = 1.0) -> None:
        """Complete with ``conditioning`` (``observation``, ``zero-shot``, or None: the
        model's own, observation when it is conditional) and classifier-free guidance scale
        ``cfg_scale`` (observation only; 1 = the conditional output alone)."""
        if not cfg_scale >= 0:
            raise InputError(f"cfg_scale must be at least 0, got {cfg_scale}")
        self.conditioning = resolve_conditioning(conditioning, self.model.observation)
        self.cfg_scale = float(cfg_scale)

    @property
    def rho_steps(self) -> int:
        """Steps of the 1,000-step chain in which completion applies the union operator rho:
        the override given to the constructor, else the paper's 10 under ``zero-shot`` and
        :data:`~sgpredict.rooms.conditioning.OBSERVATION_RHO_STEPS` under ``observation``."""
        if self.rho_steps_override is not None:
            return int(self.rho_steps_override)
        return OBSERVATION_RHO_STEPS if self.conditioning == "observation" else DEFAULT_RHO_STEPS

    def condition_of(self, prepared: Prepared, batch: int) -> Condition:
        """The :class:`Condition` of ``batch`` completions of a prepared input under this
        predictor's conditioning: the paper's (partial rooms' centres pinned to their seen part
        between the rho steps) for ``zero-shot``, free centres for ``observation``, unless
        :attr:`pin_partial_centres` says otherwise."""
        pin = self.pin_partial_centres
        return prepared.condition(
            batch, self.codec, self.union_polygon, self.rho_steps,
            pin_partial_centres=self.conditioning != "observation" if pin is None else pin,
        )  # fmt: skip

    def set_cleanup(self, cleanup: cleanup_steps.Cleanup) -> None:
        """Clean up completions and generated layouts with ``cleanup`` (a preset name, a list
        of steps, or ``default``: the ``completion`` and ``generation`` presets)."""
        if isinstance(cleanup, str) and cleanup == DEFAULT_CLEANUP:
            self.completion_steps = cleanup_steps.resolve("completion")
            self.generation_steps = cleanup_steps.resolve("generation")
        else:
            self.completion_steps = self.generation_steps = cleanup_steps.resolve(cleanup)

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

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path | None = None,
        shape_ae: Any = None,
        device: str = "cpu",
        cleanup: cleanup_steps.Cleanup = DEFAULT_CLEANUP,
        conditioning: str | None = None,
        cfg_scale: float = 1.0,
    ) -> RoomPredictor:
        """Load a room model (default: the bundled ``checkpoints/rooms.pt``) and its shape
        autoencoder (a path, a codec object, or None for the one it was trained with; see
        :func:`sgpredict.rooms.checkpoint.load_room_model`). Best-of-K generation is on when
        a calibration file made for this checkpoint lies next to it (``rooms_candidates.json``,
        :mod:`sgpredict.rooms.candidates`), except with the ``raw`` clean-up: best-of-K scores
        cleaned-up layouts, raw samples are returned one per scene. ``conditioning`` and
        ``cfg_scale``: see :meth:`set_conditioning`. A completion with a frontier is sampled in
        the frame the model was trained in (:func:`trained_frame`; :attr:`frame`)."""
        loaded = load_room_model(path, shape_ae=shape_ae, device=device)
        cfg, ckpt = loaded.config, loaded.checkpoint
        predictor = cls(
            loaded.model,
            loaded.codec,
            manhattan=bool(cfg.get("manhattan", True)),
            default_steps=int(cfg.get("default_steps", DEFAULT_SAMPLING_STEPS)),
            device=device,
            info={"checkpoint": str(loaded.path), "sha256": ckpt.sha256, **ckpt.meta},
            cleanup=cleanup,
            conditioning=conditioning,
            cfg_scale=cfg_scale,
        )
        predictor.frame = trained_frame(ckpt.meta)
        calibration_file = loaded.path.parent / CALIBRATION_FILENAME
        if calibration_file.is_file():
            verify_file(calibration_file)  # against the manifest, when it lists the file
            calibration = load_calibration(calibration_file)
            if calibration.checkpoint_sha256 == ckpt.sha256:
                predictor.calibration = calibration
                raw = isinstance(cleanup, str) and cleanup == "raw"
                predictor.candidates = 1 if raw else calibration.candidates
        return predictor

    @property
    def max_rooms(self) -> int:
        """N: the most rooms a scene may have."""
        return self.model.max_rooms

    def sampling_steps(self, steps: int | None = None, completion: bool = False) -> int:
        """The reverse steps of a run: ``steps``, or the default: the model's, and for a
        ``completion`` under observation conditioning at most
        :data:`~sgpredict.rooms.conditioning.OBSERVATION_STEPS` (InputError outside 1..T)."""
        n = self.default_steps if steps is None else int(steps)
        if steps is None and completion and self.conditioning == "observation":
            n = min(n, OBSERVATION_STEPS)
        if not 1 <= n <= self.model.num_steps:
            raise InputError(f"steps must be in 1..{self.model.num_steps}, got {n}")
        return n

    def decoder(self) -> SlotDecoder:
        """The slot decoder of this predictor's codec and post-processing."""
        return SlotDecoder(self.codec, self.to_polygon, self.max_rooms)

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
        steps = self.sampling_steps(steps)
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
                scenes.append(pick_candidate(tried, self.calibration))
        return scenes

    def decode_generated(
        self,
        out: SampleOutput,
        k: int,
        steps: int,
        seed: int = 0,
        index: int = 0,
        seconds: float = 0.0,
        cleanup: cleanup_steps.Cleanup | None = None,
    ) -> SceneGraph:
        """The scene graph of unconditioned sample ``k`` of ``out`` (rooms + connections),
        cleaned up by ``cleanup`` (default :attr:`generation_steps`); the other arguments go
        to the metadata."""
        todo = self.generation_steps if cleanup is None else cleanup_steps.resolve(cleanup)
        decoded = self.decoder().generated(out, k, todo)
        return SceneGraph(
            rooms=decoded.rooms,
            connections=decoded.connections,
            metadata={"room_predictor": self._meta(steps, seed, index, decoded.dropped, seconds)},
        )

    def complete(
        self,
        scene: SceneGraph,
        num_samples: int = 1,
        seed: int = 0,
        steps: int | None = None,
        batch_size: int = 64,
        candidates: int | None = None,
    ) -> list[SceneGraph]:
        """``num_samples`` completions of the room layer of ``scene`` (see module docstring).

        ``candidates`` K (default :attr:`completion_candidates`, else 3): layouts
        sampled per returned completion, of which the one :attr:`completion_rule` chooses is
        decoded and returned (the footprint that agrees best with :attr:`reference`, or the
        median room count; :mod:`sgpredict.rooms.candidates`); 1 returns every sample as it
        comes. ``batch_size`` counts network rows, candidates included."""
        k_cand = self._completion_k(candidates)
        self._check_size([scene])
        steps = self.sampling_steps(steps, completion=True)
        gen = torch.Generator().manual_seed(int(seed))
        footprint, layout = self._reference_of(scene, k_cand)
        prepared = self._prepare(scene, footprint)
        obs = self._observe([scene], [prepared], [layout])
        reference = footprint if self._selects(k_cand) else None
        region = self._region([prepared], [footprint])
        per_batch = max(1, batch_size // k_cand)
        results: list[SceneGraph] = []
        for start in range(0, num_samples, per_batch):
            b = min(per_batch, num_samples - start)
            rows = b * k_cand  # row i * K + j: candidate j of completion start + i
            t0 = time.perf_counter()
            out = self.model.sample(
                rows, steps=steps, generator=gen, condition=self.condition_of(prepared, rows),
                device=self.device, guidance=self._guidance_within(region, rows),
                observation=None if obs is None else obs.repeat(rows), cfg_scale=self.cfg_scale,
            )  # fmt: skip
            sample_s = time.perf_counter() - t0
            for i in range(b):
                k, chosen = self._choose(scene, prepared, out, i, k_cand, reference)
                results.append(self._completed(scene, prepared, out, k, steps, seed, start + i,
                                               sample_s / b, chosen, footprint))  # fmt: skip
        return results

    def complete_many(
        self,
        scenes: Sequence[SceneGraph],
        seed: int = 0,
        steps: int | None = None,
        batch_size: int = 64,
        candidates: int | None = None,
    ) -> list[SceneGraph]:
        """One completion of each of ``scenes``, several scenes per batch (evaluation runs).

        Same guarantees as :meth:`complete`; the samples differ from ``complete(scene,
        seed=seed)`` because the random streams are shared across the batch. ``candidates``:
        see :meth:`complete` (``batch_size`` counts network rows, candidates included).
        """
        k_cand = self._completion_k(candidates)
        scenes = list(scenes)
        self._check_size(scenes)
        steps = self.sampling_steps(steps, completion=True)
        gen = torch.Generator().manual_seed(int(seed))
        per_batch = max(1, batch_size // k_cand)
        results: list[SceneGraph] = []
        for start in range(0, len(scenes), per_batch):
            chunk = scenes[start : start + per_batch]
            refs = [self._reference_of(sc, k_cand) for sc in chunk]
            footprints = [fp for fp, _ in refs]
            preps = [self._prepare(sc, fp) for sc, fp in zip(chunk, footprints, strict=True)]
            cond = Condition.concat([self.condition_of(p, k_cand) for p in preps])
            obs = self._observe(chunk, preps, [layout for _, layout in refs])
            region = self._region(preps, footprints)
            t0 = time.perf_counter()
            out = self.model.sample(
                len(chunk) * k_cand, steps=steps, generator=gen, condition=cond,
                device=self.device, guidance=self._guidance_within(region, k_cand),
                observation=None if obs is None else obs.repeat_each(k_cand),
                cfg_scale=self.cfg_scale,
            )  # fmt: skip
            per = (time.perf_counter() - t0) / len(chunk)
            for i, (sc, prep, fp) in enumerate(zip(chunk, preps, footprints, strict=True)):
                reference = fp if self._selects(k_cand) else None
                k, chosen = self._choose(sc, prep, out, i, k_cand, reference)
                results.append(self._completed(sc, prep, out, k, steps, seed, 0, per, chosen, fp))
        return results

    # ------------------------------------------------------------------ internals
    @property
    def completion_rule(self) -> str:
        """The selection rule completion uses: :attr:`selection`, except ``count`` when the
        ``footprint`` rule has no :attr:`reference`."""
        if self.selection not in SELECTIONS:
            raise InputError(f"unknown selection {self.selection!r}; choose one of {SELECTIONS}")
        if self.selection == "footprint" and self.reference is None:
            return "count"
        return self.selection

    def _completion_k(self, candidates: int | None) -> int:
        if candidates is None:
            candidates = self.completion_candidates
        k = int(COMPLETION_CANDIDATES if candidates is None else candidates)
        if k < 1:
            raise InputError(f"candidates must be at least 1, got {k}")
        return k

    def _selects(self, k_cand: int) -> bool:
        """Whether the ``footprint`` rule chooses among ``k_cand`` candidates."""
        return k_cand > 1 and self.completion_rule == "footprint"

    @property
    def _tells_reference(self) -> bool:
        """Whether the network is told the retrieved layout: a model with reference inputs
        under observation conditioning, with a reference at hand."""
        return (
            self.model.reference
            and self.conditioning == "observation"
            and hasattr(self.reference, "reference_layout")
        )

    def _reference_of(
        self, scene: SceneGraph, k_cand: int
    ) -> tuple[BaseGeometry | None, ReferenceLayout | None]:
        """(reference footprint, retrieved layout) of ``scene``: the footprint where the
        frame, the ``footprint`` rule or the footprint prior uses it, the layout (whose
        footprint it is) where the network is also told it, i.e. for an input with a frontier
        (:func:`has_frontier`); None for what is not used or not found."""
        if self.reference is None:
            return None, None
        frames = self.frame == "reference" and has_frontier(scene)
        if self._tells_reference and has_frontier(scene):
            layout = self.reference.reference_layout(scene)
            return (None if layout is None else layout.footprint), layout
        if not (frames or self._selects(k_cand) or self._pulls_inside or self._bounds):
            return None, None
        return self.reference.reference_footprint(scene), None

    def _prior(self) -> str:
        """:attr:`footprint_prior`, checked (an :class:`InputError` for an unknown one)."""
        if self.footprint_prior not in FOOTPRINT_PRIORS:
            raise InputError(
                f"unknown footprint prior {self.footprint_prior!r}; choose one of "
                f"{FOOTPRINT_PRIORS}"
            )
        return self.footprint_prior

    @property
    def _pulls_inside(self) -> bool:
        """Whether the guidance pulls rooms into the reference footprint: a region term
        (``inside`` > 0) under the ``guide`` or ``bound`` prior."""
        on = self.guidance is not None and self.guidance.inside > 0
        return on and self._prior() != "off"

    @property
    def _bounds(self) -> bool:
        """Whether the clean-up keeps new rooms inside the reference footprint (``bound``)."""
        return self._prior() == "bound" and cleanup_steps.uses_reference(self.completion_steps)

    def _region(
        self, preps: Sequence[Prepared], footprints: Sequence[BaseGeometry | None]
    ) -> RegionField | None:
        """The reference footprints of prepared inputs (one row each), in their frames, as the
        region the guidance pulls new rooms into; None when the guidance has no region term
        or no input has a reference footprint."""
        if not self._pulls_inside or all(fp is None for fp in footprints):
            return None
        regions = [
            None if fp is None else shapely.affinity.translate(fp, -p.origin[0], -p.origin[1])
            for p, fp in zip(preps, footprints, strict=True)
        ]  # fmt: skip
        return RegionField.from_regions(regions)

    def _guidance_within(self, region: RegionField | None, k: int) -> LayoutGuidance | None:
        """The guidance of a batch whose inputs (rows of ``region``) have ``k`` samples
        each, in a row."""
        if self.guidance is None or region is None:
            return self.guidance
        return self.guidance.within(region.repeat_each(k))

    def _choose(
        self,
        scene: SceneGraph,
        prep: Prepared,
        out: SampleOutput,
        i: int,
        k_cand: int,
        reference: BaseGeometry | None,
    ) -> tuple[int, dict | None]:
        """(row of ``out``, how it was chosen) of completion ``i`` of ``scene``, whose
        ``k_cand`` candidates are rows i * K .. i * K + K - 1: the best agreement with the
        ``reference`` footprint, or without one the median room count (None: one candidate,
        nothing to choose)."""
        if k_cand == 1:
            return i, None
        rows = list(range(i * k_cand, (i + 1) * k_cand))
        counts = [int(c) for c in (out.labels[rows] != EMPTY_LABEL).sum(dim=1)]  # (K,)
        info: dict[str, Any] = {"count": k_cand, "rooms": counts}
        if reference is None or reference.is_empty:
            j = median_count_candidate(counts)
            return rows[j], {**info, "chosen": j, "rule": "median_room_count"}
        estimates = self.decoder().footprint_estimates(scene, prep, out, rows)
        j, agreement = footprint_agreement_candidate(estimates, reference, counts)
        return rows[j], {
            **info, "chosen": j, "rule": "footprint_agreement",
            "agreement": [round(a, 4) for a in agreement],
        }  # fmt: skip

    def _check_size(self, scenes: list[SceneGraph]) -> None:
        for i, scene in enumerate(scenes):
            if len(scene.rooms) > self.max_rooms:
                which = "scene" if len(scenes) == 1 else f"scene {i}"
                raise InputError(
                    f"{which} has {len(scene.rooms)} rooms; the room model handles at most "
                    f"{self.max_rooms}"
                )

    def _prepare(self, scene: SceneGraph, footprint: BaseGeometry | None = None) -> Prepared:
        """The conditioning of ``scene``, in the frame of :attr:`frame` (``footprint``: its
        reference footprint, for the ``reference`` frame)."""
        if self.frame not in FRAMES:
            raise InputError(f"unknown frame {self.frame!r}; choose one of {FRAMES}")
        origin = frame_origin(scene, footprint) if self.frame == "reference" else None
        return prepare_condition(
            scene, self.codec, self.max_rooms, self.model.geometry_dim, origin=origin
        )

    def _observe(
        self,
        scenes: Sequence[SceneGraph],
        preps: Sequence[Prepared],
        layouts: Sequence[ReferenceLayout | None] | None = None,
    ) -> Observation | None:
        """The observation of each scene (one row each), in the frame and with the geometry
        of its conditioning, with its retrieved layout (``layouts``) where the model reads
        one and the scene is sampled in the reference frame (as in training); None under
        zero-shot conditioning."""
        if self.conditioning != "observation":
            return None
        layouts = list(layouts) if layouts is not None else [None] * len(scenes)
        rows = []
        for sc, p, layout in zip(scenes, preps, layouts, strict=True):
            told = layout if self.model.reference and p.frame == "reference" else None
            rows.append(observe_scene(
                sc, p.geometry0[: len(sc.rooms)], self.max_rooms, p.origin, reference=told,
                with_reference=self.model.reference,
            ))  # fmt: skip
        return Observation.concat(rows)

    def _completed(
        self, scene, prepared, out: SampleOutput, k: int, steps: int, seed: int, index: int,
        seconds: float, chosen: dict | None = None, reference: BaseGeometry | None = None,
    ) -> SceneGraph:  # fmt: skip
        bound = reference if self._bounds else None
        decoded = self.decoder().completion(scene, prepared, out, k, self.completion_steps, bound)
        metadata = dict(scene.metadata)
        metadata["room_predictor"] = self._meta(steps, seed, index, decoded.dropped, seconds)
        metadata["room_predictor"]["frame"] = prepared.frame
        metadata["room_predictor"]["footprint_prior"] = self._prior()
        if chosen is not None:
            metadata["room_predictor"]["candidates"] = chosen
        return SceneGraph(
            format=scene.format,
            version=scene.version,
            building=scene.building.model_copy(deep=True),
            rooms=decoded.rooms,
            connections=decoded.connections,
            objects=[o.model_copy(deep=True) for o in scene.objects],
            metadata=metadata,
        )

    def _meta(self, steps: int, seed: int, index: int, dropped: list, seconds: float) -> dict:
        return {
            "variant": self.model.variant.name,
            "steps": steps,
            "seed": seed,
            "sample": index,
            "dropped": dropped,
            "sampling_seconds_per_scene": round(seconds, 4),
            "checkpoint_sha256": self.info.get("sha256"),
            **conditioning_meta(self.conditioning, self.cfg_scale, self.model.observation),
        }
