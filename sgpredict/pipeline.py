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
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from .errors import InputError, SgpredictError
from .schema import SceneGraph, check_scene

if TYPE_CHECKING:  # the room layer imports torch: loaded on first use only
    from .rooms.completer import RoomCompleter

Method = Literal["diffusion", "retrieval"]
METHODS: tuple[str, ...] = ("diffusion", "retrieval")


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
    steps: int | None = None
    #: Post-processing of decoded rooms: Manhattan projection (axis-aligned data such as
    #: 3D-FRONT and the synthetic set) or not (real scans); None = the checkpoint's setting.
    manhattan: bool | None = None
    #: Skip the clean-up steps of ours (not the paper's): overlapping new rooms are kept and
    #: objects are left as decoded (not squared to the walls or moved back into their room).
    #: Observed rooms and objects are kept exactly either way.
    raw: bool = False
    #: Layout guidance inside the room layer's reverse chain (ours, not the paper's; see
    #: :mod:`sgpredict.rooms.guidance`): rooms that do not overlap before any clean-up.
    #: None = the measured best of each task: on for completion (FID 20.5 -> 18.7 on the
    #: masked test split, 63.2 -> 58.3 on the real houses), off for unconditioned generation
    #: (where the clean-up does better without it); docs/results.md, "Layout guidance".
    guidance: bool | None = None
    _rooms: RoomCompleter | None = field(default=None, repr=False)
    _objects: object | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")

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
            folder = self._folder()
            if self.method == "diffusion":
                from .rooms.predictor import RoomPredictor

                # the shape autoencoder is found by the SHA-256 the room model records
                cleanup = "raw" if self.raw else "default"
                predictor = RoomPredictor.from_checkpoint(
                    folder / "rooms.pt", device=self.device, cleanup=cleanup
                )
                if self.manhattan is not None and self.manhattan != predictor.manhattan:
                    from .rooms.predictor import postprocess_to_polygon

                    predictor.manhattan = self.manhattan
                    predictor.to_polygon = postprocess_to_polygon(self.manhattan)
                self._rooms = predictor
            else:
                from .baselines.retrieval import RetrievalCompleter, RetrievalIndex

                self._rooms = RetrievalCompleter(
                    RetrievalIndex.load(folder / "retrieval_index.jsonl.gz")
                )
        return self._rooms

    @property
    def objects(self):
        """The object-layer predictor (loaded on first use)."""
        if self._objects is None:
            from .objects.predictor import ObjectPredictor

            self._objects = ObjectPredictor.from_checkpoint(
                self._folder() / "objects.pt", device=self.device
            )
            self._objects.fit_to_room = not self.raw
        return self._objects

    @property
    def max_rooms(self) -> int | None:
        return self.rooms.max_rooms

    def complete(self, scene: SceneGraph, num_samples: int = 1, seed: int = 0) -> list[SceneGraph]:
        """``num_samples`` completed hypotheses of ``scene`` (each a valid scene graph)."""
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
                sample = self.objects.furnish(sample, seed=seed + 7919 * (i + 1), steps=self.steps)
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
            samples = self.objects.furnish_many(samples, seed=seed + 7919, steps=self.steps)
        return [self._finish(sc, sample, 0, seed) for sc, sample in zip(scenes, samples,
                                                                        strict=True)]  # fmt: skip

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
                scene = self.objects.furnish(scene, seed=seed + 7919 * (i + 1), steps=self.steps)
            out.append(self._finish(SceneGraph(), scene, i, seed))
        return out

    def _guide(self, completion: bool) -> None:
        """Layout guidance of the diffusion room predictor for the task at hand."""
        on = completion if self.guidance is None else self.guidance
        self.rooms.use_guidance(on)

    def _finish(self, source: SceneGraph, sample: SceneGraph, index: int, seed: int) -> SceneGraph:
        metadata = dict(sample.metadata)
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
