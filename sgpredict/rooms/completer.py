"""The interface of a room-layer completer, whatever its method.

:class:`RoomCompleter` is what :class:`sgpredict.pipeline.Completer` needs of its room layer:
the diffusion :class:`sgpredict.rooms.predictor.RoomPredictor` (the paper's method) and the
retrieval baseline :class:`sgpredict.baselines.retrieval.RetrievalCompleter` both provide it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from ..schema import SceneGraph


@runtime_checkable
class RoomCompleter(Protocol):
    """Completes the room layer of partial scene graphs (objects pass through untouched)."""

    @property
    def max_rooms(self) -> int | None:
        """The most rooms an input scene may have (None: no limit)."""
        ...

    def complete(
        self, scene: SceneGraph, num_samples: int = 1, seed: int = 0, steps: int | None = None
    ) -> list[SceneGraph]:
        """``num_samples`` completions of ``scene`` (``steps``: reverse diffusion steps of a
        sampling method, None for its default; ignored by methods that do not sample)."""
        ...

    def complete_many(
        self,
        scenes: Sequence[SceneGraph],
        seed: int = 0,
        steps: int | None = None,
        batch_size: int = 64,
    ) -> list[SceneGraph]:
        """One completion of each of ``scenes`` (``batch_size`` scenes at a time where the
        method batches)."""
        ...
