"""The bundled room model reads a room's category from the objects seen in it."""

from __future__ import annotations

from collections import Counter

import pytest

from sgpredict.checkpoints import bundled_checkpoint_dir
from sgpredict.pipeline import Completer
from sgpredict.schema import SceneGraph

pytestmark = pytest.mark.skipif(
    not (bundled_checkpoint_dir() / "rooms.pt").exists(), reason="bundled checkpoints absent"
)

LIVING = {"living_room", "living_dining_room", "lounge"}


def sofa_room() -> SceneGraph:
    """One partly seen 5 x 4 m room of unknown category holding a sofa and a TV stand."""
    return SceneGraph.model_validate({
        "building": {"id": "B0", "name": "sofa room"},
        "rooms": [{"id": "R0", "label": None, "status": "partial",
                   "polygon": [[0, 0], [5, 0], [5, 4], [0, 4]]}],
        "objects": [
            {"id": "O0", "room": "R0", "label": "sofa", "position": [2.5, 0.5, 0.4],
             "size": [2.2, 0.9, 0.8], "yaw": 0.0, "status": "observed"},
            {"id": "O1", "room": "R0", "label": "tv_stand", "position": [2.5, 3.75, 0.25],
             "size": [1.6, 0.45, 0.5], "yaw": 3.14159, "status": "observed"},
        ],
    })  # fmt: skip


def test_a_room_with_a_sofa_and_a_tv_stand_is_completed_as_a_living_room():
    completer = Completer(with_objects=False, guidance=False, steps=25)
    out = completer.complete(sofa_room(), num_samples=16, seed=0)
    labels = Counter(next(r.label for r in s.rooms if r.id == "R0") for s in out)
    assert sum(labels[k] for k in LIVING) > 8, labels
    # the same room with its objects removed says nothing about its category
    empty = sofa_room().model_copy(update={"objects": []})
    out = completer.complete(empty, num_samples=16, seed=0)
    bare = Counter(next(r.label for r in s.rooms if r.id == "R0") for s in out)
    assert sum(bare[k] for k in LIVING) < sum(labels[k] for k in LIVING), bare
