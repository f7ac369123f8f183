"""Training data for the object layer: every labelled room of a set of scenes as slots."""

from __future__ import annotations

import torch
from torch.utils.data import Dataset

from ..schema import SceneGraph
from .encoding import MAX_OBJECTS, EncodedRoom, ObjectBounds, collate, encode_room


class ObjectRoomDataset(Dataset):
    """Rooms with a known category (and their objects) encoded once, in the room frame.

    Rooms with more than M objects keep their first M (``truncated`` counts them). Items are
    dicts of tensors without batch dimension (``labels`` (M,), ``geometry`` (M, 8),
    ``present`` (M,), ``boundary`` (P, 4), ``room_label`` ()); the default DataLoader
    collation stacks them into the batch layout of :func:`~sgpredict.objects.encoding.collate`.
    Augmentation (slot permutation, 90-degree turns) happens per batch in training
    (:func:`~sgpredict.objects.encoding.augment_batch`).
    """

    def __init__(self, scenes: list[SceneGraph], bounds: ObjectBounds) -> None:
        self.bounds = bounds
        self.rooms: list[EncodedRoom] = []
        self.truncated = 0
        for scene in scenes:
            by_room: dict[str, list] = {}
            for obj in scene.objects:
                by_room.setdefault(obj.room, []).append(obj)
            for room in scene.rooms:
                if room.label is None:
                    continue
                objs = by_room.get(room.id, [])
                if len(objs) > MAX_OBJECTS:
                    self.truncated += 1
                self.rooms.append(encode_room(room, objs, bounds))

    def __len__(self) -> int:
        return len(self.rooms)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        batch = collate([self.rooms[index]])
        return {k: v[0] for k, v in batch.items()}

    def batch(self, indices: list[int]) -> dict[str, torch.Tensor]:
        """Collated batch of the given rooms."""
        return collate([self.rooms[i] for i in indices])
