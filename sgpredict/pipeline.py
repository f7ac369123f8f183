"""End-to-end completion: the room layer first, then the objects of every room.

``Completer`` holds the loaded predictors; ``complete`` turns one partial scene graph into
``num_samples`` completed hypotheses:

1. room layer: diffusion (:class:`sgpredict.rooms.predictor.RoomPredictor`, the paper's
   method) or retrieval (:class:`sgpredict.baselines.retrieval.RetrievalCompleter`);
   observed rooms come back unchanged, partial rooms are completed around their seen part,
   new rooms and connections are marked ``predicted``;
2. object layer (:class:`sgpredict.objects.predictor.ObjectPredictor`): every room with a
   known category is furnished around its observed objects, which are kept unchanged;
3. hierarchy: the building node is kept (one building over all rooms); every object has its
   room as parent; each hypothesis is validated with :func:`sgpredict.schema.check_scene`
   before it is returned.

``Completer.complete_each`` does the same for many inputs at once, their network calls batched
together (``sgpredict complete DIR``, :mod:`sgpredict.batch`). Run times never go into the
returned scene graphs (the same input and seed give the same bytes); they add up in
``Completer.timings``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from .errors import InputError, SgpredictError
from .schema import SceneGraph, check_scene

if TYPE_CHECKING:  # the room layer imports torch: loaded on first use only
    from .rooms.completer import RoomCompleter

Method = Literal["diffusion", "retrieval"]
METHODS: tuple[str, ...] = ("diffusion", "retrieval")

#: Per-run timings that predictors record in their metadata, kept out of the output files:
#: metadata key -> key of :attr:`Completer.timings` (summed over the completed scenes).
TIMING_KEYS = {"sampling_seconds_per_scene": "room_network_s"}
#: The retrieval index of a checkpoint folder (the retrieval baseline; the reference footprint
#: of the diffusion completion's frame and ``footprint`` selection).
RETRIEVAL_INDEX = "retrieval_index.jsonl.gz"
#: Training scenes the reference footprint (the ``reference`` frame and the ``footprint``
#: selection) aligns to each input (the retrieval baseline's own is 120; fewer keep a
#: completion fast).
REFERENCE_RETRIEVAL_CANDIDATES = 20


@dataclass
class Completer:
    """Loads the predictors once and completes scenes with them.

    ``checkpoints`` is a folder holding ``rooms.pt``, ``shape_ae.pt``, ``objects.pt`` and
    ``retrieval_index.jsonl.gz`` (default: the bundled ``checkpoints/`` folder).
    """

    method: str = "diffusion"
    checkpoints: Path | None = None
    device: str = "cpu"
    with_objects: bool = True
    #: Reverse diffusion steps of both layers (None: each model's own; a completion under
    #: observation conditioning runs fewer room steps, ``OBSERVATION_STEPS``).
    steps: int | None = None
    #: Reverse steps of the object layer alone (None: ``steps``).
    object_steps: int | None = None
    #: Post-processing of decoded rooms: Manhattan projection (axis-aligned data such as
    #: 3D-FRONT and the synthetic set) or not (real scans); None = the checkpoint's setting.
    manhattan: bool | None = None
    #: Skip the clean-up steps of ours (not the paper's): overlapping new rooms are kept and
    #: objects are left as decoded (not squared to the walls or moved back into their room).
    #: Observed rooms and objects are kept exactly either way.
    raw: bool = False
    #: Layout guidance inside the room layer's reverse chain (ours, not the paper's; see
    #: :mod:`sgpredict.rooms.guidance`): rooms that do not overlap before any clean-up (and in
    #: a completion stay inside the reference footprint).
    #: None = the measured best of each task: on for completion (the unconditional room
    #: model's FID 20.5 -> 18.7 on the masked test split, 63.2 -> 58.3 on the real houses),
    #: off for unconditioned generation
    #: (where the clean-up does better without it); docs/results.md, "Unconditioned generation".
    guidance: bool | None = None
    #: torch CPU threads (``torch.set_num_threads``), set when the first predictor loads;
    #: None leaves torch's setting. One thread is the default: the networks are small, so a
    #: second thread gains little on an idle machine (one-scene latency 1.09 -> 0.94 s on two
    #: cores), while on a busy one torch's threads spin waiting on each other (one completion
    #: 1.2 s CPU with one thread, 8 s with two; benchmarks/cli_speed.py, docs/benchmarks.md).
    threads: int | None = 1
    #: Completion conditioning of the diffusion room layer
    #: (:data:`sgpredict.rooms.conditioning.CONDITIONINGS`): ``observation`` (a conditional
    #: room model is told what is known), ``zero-shot`` (the paper's replacement only), None =
    #: the checkpoint's own (observation when it is conditional). ``cfg_scale``: classifier-free
    #: guidance scale of observation conditioning (1: the conditional output alone).
    conditioning: str | None = None
    cfg_scale: float = 1.0
    #: Diffusion completion, best-of-K: room layouts sampled per returned hypothesis, of which
    #: one is decoded and kept; 1 keeps every sample; None the predictor's default
    #: (:data:`sgpredict.rooms.candidates.COMPLETION_CANDIDATES`).
    candidates: int | None = None
    #: Which candidate a diffusion completion keeps (:data:`sgpredict.rooms.candidates.
    #: SELECTIONS`): ``footprint``, the one whose footprint agrees best with the nearest
    #: training layout aligned to the observed rooms (the folder's retrieval index); ``count``,
    #: the median room count. None: ``footprint`` when the checkpoint folder has a retrieval
    #: index, else ``count``.
    selection: str | None = None
    #: Diffusion completion of a closed input (every room fully observed, no partial room):
    #: False keeps new rooms only in the gaps of the observed building (the clean-up's
    #: :class:`~sgpredict.rooms.cleanup.ClosedInput` step); True grows the building as if it
    #: had a frontier.
    grow_closed: bool = False
    #: Diffusion completion: the connections of new rooms run through shared walls (the
    #: clean-up's :func:`~sgpredict.rooms.cleanup.through_walls`: a connection to a room left
    #: metres away is dropped and the graph joined again through the room between). Off by
    #: default: it changes the category pairs of the connections (docs/results.md).
    through_walls: bool = False
    #: Diffusion completion: the frame an input with a partly seen room is sampled in
    #: (:data:`sgpredict.rooms.conditioning.FRAMES`): ``reference``, centred on the nearest
    #: training layout aligned to its rooms (the folder's retrieval index; without one, as
    #: ``seen``), or ``seen``, centred on its seen outlines. None: the frame the room model
    #: was trained in (:func:`sgpredict.rooms.predictor.trained_frame`).
    frame: str | None = None
    #: Diffusion completion: how the reference footprint (the nearest training layout aligned
    #: to the input's rooms, with them; the folder's retrieval index) bounds the new rooms
    #: (:data:`sgpredict.rooms.predictor.FOOTPRINT_PRIORS`): ``guide`` (layout guidance pulls
    #: the new and partly seen rooms into it), ``bound`` (the clean-up also keeps new rooms
    #: inside it: nearer the truth, less realistic) or ``off`` (it only centres the frame and
    #: chooses among the candidates). None: ``guide``.
    footprint_prior: str | None = None
    #: Seconds spent per stage since the completer was made (``room_network_s``: the room
    #: network's reverse chains; ``rooms_s``/``objects_s``: the layers of batched runs).
    timings: dict[str, float] = field(default_factory=dict, repr=False)
    _rooms: RoomCompleter | None = field(default=None, repr=False)
    _objects: object | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        if self.selection is not None:
            from .rooms.candidates import SELECTIONS  # (imports torch: only when one is named)

            if self.selection not in SELECTIONS:
                raise InputError(
                    f"unknown selection {self.selection!r}; choose one of {', '.join(SELECTIONS)}"
                )
        if self.frame is not None:
            from .rooms.conditioning import FRAMES  # (imports torch: only when one is named)

            if self.frame not in FRAMES:
                raise InputError(f"unknown frame {self.frame!r}; choose one of {', '.join(FRAMES)}")
        if self.footprint_prior is not None:
            from .rooms.predictor import FOOTPRINT_PRIORS  # (imports torch: only when named)

            if self.footprint_prior not in FOOTPRINT_PRIORS:
                raise InputError(
                    f"unknown footprint prior {self.footprint_prior!r}; choose one of "
                    f"{', '.join(FOOTPRINT_PRIORS)}"
                )
        if self.candidates is not None and int(self.candidates) < 1:
            raise InputError(f"--candidates must be at least 1, got {self.candidates}")
        for flag, value in (("--steps", self.steps), ("--object-steps", self.object_steps)):
            if value is not None and int(value) < 1:
                raise InputError(f"{flag} must be at least 1, got {value}")

    def _set_threads(self) -> None:
        if self.threads is not None and self.device == "cpu":
            import torch

            if torch.get_num_threads() != self.threads:
                torch.set_num_threads(max(1, int(self.threads)))

    def _folder(self) -> Path:
        from .checkpoints import bundled_checkpoint_dir

        folder = Path(self.checkpoints) if self.checkpoints else bundled_checkpoint_dir()
        if not folder.is_dir():
            raise InputError(f"{folder}: checkpoint folder not found")
        return folder

    @property
    def rooms(self) -> RoomCompleter:
        """The room-layer completer of :attr:`method` (loaded on first use)."""
        if self._rooms is None:
            self._set_threads()
            folder = self._folder()
            if self.method == "diffusion":
                from .rooms.predictor import RoomPredictor

                # the shape autoencoder is found by the SHA-256 the room model records
                cleanup = "raw" if self.raw else "default"
                predictor = RoomPredictor.from_checkpoint(
                    folder / "rooms.pt",
                    device=self.device,
                    cleanup=cleanup,
                    conditioning=self.conditioning,
                    cfg_scale=self.cfg_scale,
                )
                if self.candidates is not None:
                    predictor.completion_candidates = int(self.candidates)
                index = folder / RETRIEVAL_INDEX
                if self.selection == "footprint" and not index.is_file():
                    raise InputError(
                        f"{folder}: no {RETRIEVAL_INDEX} for the footprint selection; "
                        "use --selection count"
                    )
                if self.frame is not None:
                    predictor.frame = self.frame
                if self.footprint_prior is not None:
                    predictor.footprint_prior = self.footprint_prior
                if index.is_file():
                    from .baselines.retrieval import RetrievalReference

                    # read on the first completion that uses it (the frame, the selection,
                    # the guidance's region or the clean-up's Confine and notch filling)
                    predictor.reference = RetrievalReference(index, REFERENCE_RETRIEVAL_CANDIDATES)
                predictor.selection = "count" if self.selection == "count" else "footprint"
                if self.grow_closed:
                    from .rooms.cleanup import ClosedInput, without

                    predictor.completion_steps = without(predictor.completion_steps, ClosedInput)
                if self.through_walls:
                    from .rooms.cleanup import through_walls

                    predictor.completion_steps = through_walls(predictor.completion_steps)
                if self.manhattan is not None and self.manhattan != predictor.manhattan:
                    predictor.set_manhattan(self.manhattan)
                self._rooms = predictor
            else:
                from .baselines.retrieval import RetrievalCompleter, RetrievalIndex

                self._rooms = RetrievalCompleter(RetrievalIndex.load(folder / RETRIEVAL_INDEX))
        return self._rooms

    @property
    def objects(self):
        """The object-layer predictor (loaded on first use)."""
        if self._objects is None:
            self._set_threads()
            from .objects.predictor import ObjectPredictor

            self._objects = ObjectPredictor.from_checkpoint(
                self._folder() / "objects.pt", device=self.device
            )
            self._objects.fit_to_room = not self.raw
        return self._objects

    @property
    def max_rooms(self) -> int | None:
        return self.rooms.max_rooms

    def complete(
        self,
        scene: SceneGraph,
        num_samples: int = 1,
        seed: int = 0,
        *,
        samples: int | None = None,
    ) -> list[SceneGraph]:
        """``num_samples`` completed hypotheses of ``scene`` (each a valid scene graph).

        ``samples`` is another name for ``num_samples`` (``complete(scene, samples=8)``).
        The same ``scene`` and ``seed`` give the same hypotheses.
        """
        if samples is not None:
            num_samples = samples
        if num_samples < 1:
            raise InputError(f"--samples must be at least 1, got {num_samples}")
        limit = self.max_rooms
        if limit is not None and len(scene.rooms) > limit:
            raise InputError(
                f"the scene has {len(scene.rooms)} rooms; the room model supports at most {limit}"
            )
        if not any(r.status in ("observed", "partial") for r in scene.rooms):
            if self.method == "retrieval":
                raise InputError("retrieval completion needs at least one observed or partial room")
        if self.method == "diffusion":
            self._guide(completion=True)
        samples = self.rooms.complete(scene, num_samples=num_samples, seed=seed, steps=self.steps)
        completed = []
        for i, sample in enumerate(samples):
            if self.with_objects:
                sample = self.objects.furnish(
                    sample, seed=seed + 7919 * (i + 1), steps=self._object_steps
                )
            completed.append(self._finish(scene, sample, i, seed))
        return completed

    def complete_many(
        self, scenes: list[SceneGraph], seed: int = 0, batch_size: int = 64
    ) -> list[SceneGraph]:
        """One completed hypothesis of each of ``scenes``, many scenes per network batch
        (evaluation runs; much faster per scene than :meth:`complete`). The samples differ from
        ``complete(scene, seed=seed)`` because the random streams are shared across a batch."""
        if self.method != "diffusion":
            return [self.complete(sc, num_samples=1, seed=seed + i)[0]
                    for i, sc in enumerate(scenes)]  # fmt: skip
        limit = self.max_rooms
        for i, sc in enumerate(scenes):
            if limit is not None and len(sc.rooms) > limit:
                raise InputError(
                    f"scene {i} has {len(sc.rooms)} rooms; the room model supports at most {limit}"
                )
        self._guide(completion=True)
        samples = self.rooms.complete_many(
            scenes, seed=seed, steps=self.steps, batch_size=batch_size
        )
        if self.with_objects:
            samples = self.objects.furnish_many(samples, seed=seed + 7919, steps=self._object_steps)
        return [self._finish(sc, sample, 0, seed) for sc, sample in zip(scenes, samples,
                                                                        strict=True)]  # fmt: skip

    def check_input(self, scene: SceneGraph) -> None:
        """Raise :class:`InputError` when ``scene`` cannot be completed by this completer."""
        limit = self.max_rooms
        if limit is not None and len(scene.rooms) > limit:
            raise InputError(
                f"the scene has {len(scene.rooms)} rooms; the room model supports at most {limit}"
            )
        if self.method == "retrieval" and not any(
            r.status in ("observed", "partial") for r in scene.rooms
        ):
            raise InputError("retrieval completion needs at least one observed or partial room")

    def complete_each(
        self,
        scenes: Sequence[SceneGraph],
        num_samples: int = 1,
        seed: int = 0,
        batch_size: int = 64,
        progress: Callable[[int], None] | None = None,
    ) -> list[list[SceneGraph] | SgpredictError]:
        """``num_samples`` hypotheses of every one of ``scenes``, the network calls of many
        inputs batched together (``batch_size`` hypotheses per room-network batch; the object
        network takes every room of a batch at once).

        Entry i is the list of hypotheses of ``scenes[i]``, or the :class:`SgpredictError` that
        scene gave (too many rooms, ...): one bad input does not stop the others.
        ``progress(n)`` is called as ``n`` more hypotheses are done. The same ``scenes``,
        ``num_samples``, ``seed`` and ``batch_size`` give the same results; the random streams
        are shared across a batch, so a scene's hypotheses differ from ``complete(scene)``.
        """
        if num_samples < 1:
            raise InputError(f"--samples must be at least 1, got {num_samples}")
        results: list[list[SceneGraph] | SgpredictError] = [[] for _ in scenes]
        jobs: list[tuple[int, int]] = []  # (scene index, sample index)
        for i, scene in enumerate(scenes):
            try:
                self.check_input(scene)
            except SgpredictError as exc:
                results[i] = exc
                continue
            jobs += [(i, k) for k in range(num_samples)]
        if self.method != "diffusion":
            for i in sorted({i for i, _ in jobs}):
                try:
                    results[i] = self.complete(scenes[i], num_samples=num_samples, seed=seed)
                except SgpredictError as exc:
                    results[i] = exc
                if progress is not None:
                    progress(num_samples)
            return results
        import time

        self._guide(completion=True)
        size = max(1, int(batch_size))
        for c, start in enumerate(range(0, len(jobs), size)):
            chunk = jobs[start : start + size]
            chunk_seed = seed + 1_000_003 * c
            t0 = time.perf_counter()
            samples = self.rooms.complete_many(
                [scenes[i] for i, _ in chunk], seed=chunk_seed, steps=self.steps, batch_size=size
            )
            t1 = time.perf_counter()
            if self.with_objects:
                samples = self.objects.furnish_many(
                    samples, seed=chunk_seed + 7919, steps=self._object_steps
                )
            t2 = time.perf_counter()
            for (i, k), sample in zip(chunk, samples, strict=True):
                out = results[i]
                assert isinstance(out, list)
                out.append(self._finish(scenes[i], sample, k, seed))
            self._add_time("rooms_s", t1 - t0)
            self._add_time("objects_s", t2 - t1)
            self._add_time("finish_s", time.perf_counter() - t2)
            if progress is not None:
                progress(len(chunk))
        return results

    @property
    def _object_steps(self) -> int | None:
        return self.steps if self.object_steps is None else self.object_steps

    def _add_time(self, key: str, seconds: float) -> None:
        self.timings[key] = self.timings.get(key, 0.0) + seconds

    def generate(
        self, num_scenes: int, seed: int = 0, batch_size: int = 64, candidates: int | None = None
    ) -> list[SceneGraph]:
        """Unconditioned generation of ``num_scenes`` buildings (diffusion only). ``candidates``:
        layouts sampled per building, the most compact for its room count kept (default: the
        room predictor's, :attr:`sgpredict.rooms.predictor.RoomPredictor.candidates`)."""
        if self.method != "diffusion":
            raise InputError("unconditioned generation needs --method diffusion")
        self._guide(completion=False)
        scenes = self.rooms.generate(
            num_scenes, seed=seed, steps=self.steps, batch_size=batch_size, candidates=candidates
        )
        out = []
        for i, scene in enumerate(scenes):
            if self.with_objects:
                scene = self.objects.furnish(
                    scene, seed=seed + 7919 * (i + 1), steps=self._object_steps
                )
            out.append(self._finish(SceneGraph(), scene, i, seed))
        return out

    def furnish(self, scene: SceneGraph, seed: int = 0) -> SceneGraph:
        """Only the object layer: ``scene`` with its rooms and connections exactly as given (no
        room added or changed) and every room of known category furnished around its observed
        objects, which come back unchanged; nothing is placed on top of them."""
        if not scene.rooms:
            raise InputError("the scene has no rooms to furnish")
        result = self.objects.furnish(scene, seed=seed, steps=self._object_steps)
        metadata = dict(result.metadata)
        metadata["furnish"] = {"seed": seed, "objects": "diffusion"}
        result = result.model_copy(update={"metadata": metadata})
        problems = check_scene(result)
        if problems:
            raise SgpredictError(
                f"internal error: the furnished scene is not a valid scene graph ({problems[0]}); "
                "please report this with the input file"
            )
        return result

    def _guide(self, completion: bool) -> None:
        """Layout guidance of the diffusion room predictor for the task at hand."""
        from .rooms.guidance import COMPLETION_GUIDANCE

        on = completion if self.guidance is None else self.guidance
        self.rooms.use_guidance(on, **(COMPLETION_GUIDANCE if completion else {}))

    def _finish(self, source: SceneGraph, sample: SceneGraph, index: int, seed: int) -> SceneGraph:
        metadata = dict(sample.metadata)
        # Timings vary from run to run: they go to ``timings``, not into the scene graph, so
        # the same input and seed give byte-identical files.
        room_info = metadata.get("room_predictor")
        if isinstance(room_info, dict) and TIMING_KEYS.keys() & room_info.keys():
            room_info = dict(room_info)
            for key in TIMING_KEYS.keys() & room_info.keys():
                self._add_time(TIMING_KEYS[key], float(room_info.pop(key)))
            metadata["room_predictor"] = room_info
        info = dict(metadata.get("completion", {}))
        info.update(
            {
                "method": self.method,
                "sample": index,
                "seed": seed,
                "objects": "diffusion" if self.with_objects else "none",
            }
        )
        metadata["completion"] = info
        result = sample.model_copy(update={"building": source.building, "metadata": metadata})
        problems = check_scene(result)
        if problems:
            raise SgpredictError(
                f"internal error: completed sample {index} is not a valid scene graph "
                f"({problems[0]}); please report this with the input file"
            )
        return result


def furnish_report(source: SceneGraph, result: SceneGraph) -> dict:
    """What :meth:`Completer.furnish` did: rooms, observed and predicted objects per room."""
    before = {o.id for o in source.objects}
    per_room = {
        r.id: {
            "label": r.label,
            "observed": sum(1 for o in result.objects if o.room == r.id and o.id in before),
            "predicted": sum(1 for o in result.objects if o.room == r.id and o.id not in before),
        }
        for r in result.rooms
    }
    return {
        "rooms": len(result.rooms),
        "observed_objects": len(before),
        "predicted_objects": len(result.objects) - len(before),
        "per_room": per_room,
    }


def default_manhattan(scene: SceneGraph) -> bool | None:
    """Manhattan post-processing unless the input is a real scan (Hydra, Matterport3D): those
    are not axis-aligned. None leaves the checkpoint's own setting."""
    source = str(scene.metadata.get("source", "")).lower()
    return False if source in ("hydra", "mp3d", "matterport3d") else None


def sample_paths(output: str, count: int) -> list[str]:
    """Where ``count`` hypotheses go for ``-o OUTPUT``: OUT itself for one, else OUT_000.json...

    A ``.jsonl`` output or ``-`` holds all of them in one stream instead (returns ``[output]``).
    """
    if count == 1 or output == "-" or output.endswith(".jsonl"):
        return [output]
    path = Path(output)
    suffix = path.suffix or ".json"
    return [str(path.with_name(f"{path.stem}_{i:03d}{suffix}")) for i in range(count)]


def training_retrieval(train_file: str | Path, max_rooms: int, candidates: int):
    """The retrieval a reference room model trains with: a
    :class:`~sgpredict.baselines.retrieval.RetrievalCompleter` over the usable scenes of
    ``train_file`` in order (entry i = scene i, so a scene can be left out of its own
    retrievals), aligning ``candidates`` training scenes per input as completion does."""
    from .baselines.retrieval import RetrievalCompleter, RetrievalIndex
    from .io.json import load_scenes
    from .rooms.data import usable_scenes

    scenes = usable_scenes([sc for _, sc in load_scenes(Path(train_file))], max_rooms)
    index = RetrievalIndex(scenes)
    if len(index) != len(scenes):
        raise InputError(f"{train_file}: a training scene has no labelled room to retrieve")
    return RetrievalCompleter(index, candidates)
