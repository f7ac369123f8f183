"""A few hand-made furnished rooms (for tests, benchmarks and smoke runs without a dataset).

Not training data: the bundled model is trained on the synthetic dataset
(``sgpredict data synth``). These rooms only need to be valid and varied enough to exercise
encoding, training steps, completion and decoding.
"""

from __future__ import annotations

import math

import numpy as np

from ..schema import Room, SceneGraph, SceneObject

# (room label, [(object label, (x, y) fraction of the room box, size (sx, sy, sz), yaw)])
_FURNISHINGS: dict[
    str, list[tuple[str, tuple[float, float], tuple[float, float, float], float]]
] = {
    "bedroom": [
        ("double_bed", (0.5, 0.4), (1.6, 2.0, 0.5), 0.0),
        ("nightstand", (0.2, 0.15), (0.45, 0.4, 0.5), 0.0),
        ("nightstand", (0.8, 0.15), (0.45, 0.4, 0.5), 0.0),
        ("wardrobe", (0.5, 0.92), (1.8, 0.6, 2.2), math.pi),
        ("ceiling_lamp", (0.5, 0.5), (0.5, 0.5, 0.3), 0.0),
    ],
    "living_room": [
        ("sofa", (0.5, 0.15), (2.2, 0.9, 0.8), 0.0),
        ("coffee_table", (0.5, 0.4), (1.1, 0.6, 0.45), 0.0),
        ("tv_stand", (0.5, 0.92), (1.8, 0.45, 0.5), math.pi),
        ("armchair", (0.15, 0.45), (0.8, 0.8, 0.8), -math.pi / 2),
        ("plant", (0.9, 0.1), (0.4, 0.4, 1.2), 0.0),
        ("floor_lamp", (0.1, 0.1), (0.35, 0.35, 1.6), 0.0),
    ],
    "kitchen": [
        ("kitchen_cabinet", (0.5, 0.1), (2.4, 0.6, 0.9), 0.0),
        ("refrigerator", (0.9, 0.1), (0.7, 0.7, 1.8), 0.0),
        ("stove", (0.3, 0.1), (0.6, 0.6, 0.9), 0.0),
        ("sink", (0.6, 0.1), (0.6, 0.5, 0.9), 0.0),
    ],
    "bathroom": [
        ("toilet", (0.2, 0.15), (0.4, 0.7, 0.8), 0.0),
        ("sink", (0.6, 0.1), (0.6, 0.5, 0.9), 0.0),
        ("shower", (0.8, 0.8), (0.9, 0.9, 2.0), 0.0),
    ],
}


def toy_scene(
    n_rooms: int = 4, seed: int = 0, furnished: bool = True, scene_id: str = "toy"
) -> SceneGraph:
    """A row of ``n_rooms`` rectangular rooms (labels cycling through bedroom, living room,
    kitchen, bathroom), each with jittered sizes and, if ``furnished``, its objects."""
    rng = np.random.default_rng(seed)
    labels = list(_FURNISHINGS)
    rooms: list[Room] = []
    objects: list[SceneObject] = []
    x0 = 0.0
    for i in range(n_rooms):
        label = labels[i % len(labels)]
        w = float(rng.uniform(3.0, 5.0))
        h = float(rng.uniform(3.0, 4.5))
        rid = f"{scene_id}_r{i}"
        rooms.append(
            Room(
                id=rid,
                label=label,
                polygon=[(x0, 0.0), (x0 + w, 0.0), (x0 + w, h), (x0, h)],
                floor_height=0.0,
                ceiling_height=2.8,
            )
        )
        if furnished:
            for j, (obj, (fx, fy), size, yaw) in enumerate(_FURNISHINGS[label]):
                jitter = rng.normal(0.0, 0.03, size=2)
                z = 2.6 if obj == "ceiling_lamp" else size[2] / 2
                objects.append(
                    SceneObject(
                        id=f"{rid}_o{j}",
                        room=rid,
                        label=obj,
                        position=(x0 + (fx + jitter[0]) * w, (fy + jitter[1]) * h, z),
                        size=size,
                        yaw=yaw,
                    )
                )
        x0 += w
    return SceneGraph(rooms=rooms, objects=objects, metadata={"source": "toy", "seed": seed})


def toy_scenes(count: int, n_rooms: int = 4, seed: int = 0) -> list[SceneGraph]:
    """``count`` furnished toy scenes with seeds ``seed``, ``seed + 1``, ..."""
    return [toy_scene(n_rooms, seed + k, scene_id=f"toy{seed + k}") for k in range(count)]
