"""The procedural apartment generator: complete synthetic scene graphs.

``generate_scene(rng, index)`` draws one apartment: a floor plan (:mod:`.layout`: Manhattan
rooms tiling a footprint that fits the 12 m x 12 m evaluation window, doors only through shared
walls at least 0.9 m long, every room reachable) and its furniture (:mod:`.furniture`).
``generate_scenes(n, seed)`` yields scenes 0..n-1; scene ``i`` is drawn from a generator seeded
with ``(seed, i)`` only, so any subset can be regenerated independently (in parallel, or to
resume an interrupted run) and the same seed always gives the same scenes.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..schema import Building, Connection, Room, SceneGraph, SceneObject
from .furniture import furnish_room
from .layout import sample_plan

GENERATOR_VERSION = "2"


def scene_rng(seed: int, index: int) -> np.random.Generator:
    """The random generator of scene ``index`` of a run with ``seed`` (independent streams)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def scene_name(index: int) -> str:
    """File stem of scene ``index`` (``scene_00042``)."""
    return f"scene_{index:05d}"


def generate_scene(rng: np.random.Generator, index: int = 0, seed: int | None = None) -> SceneGraph:
    """One synthetic apartment as a complete scene graph (every entry ``observed``).

    ``index`` and ``seed`` are only recorded in the metadata; all randomness comes from ``rng``.
    """
    plan = sample_plan(rng)
    ceiling = round(float(rng.uniform(2.6, 3.0)), 2)
    rooms: list[Room] = []
    for k, r in enumerate(plan.rooms):
        coords = [(float(x), float(y)) for x, y in r.poly.exterior.coords[:-1]]
        rooms.append(
            Room(
                id=f"R{k}",
                label=r.label,
                polygon=coords,
                floor_height=0.0,
                ceiling_height=ceiling,
                status="observed",
            )
        )
    connections = [
        Connection(source=f"R{a}", target=f"R{b}", status="observed") for a, b, _ in plan.doors
    ]
    doors_of: dict[int, list[tuple[float, float, float, float]]] = {
        k: [] for k in range(len(plan.rooms))
    }
    for a, b, seg in plan.doors:
        doors_of[a].append(seg)
        doors_of[b].append(seg)
    objects: list[SceneObject] = []
    for k, r in enumerate(plan.rooms):
        for p in furnish_room(rng, r.label, r.poly, doors_of[k], ceiling):
            objects.append(
                SceneObject(
                    id=f"O{len(objects)}",
                    room=f"R{k}",
                    label=p.label,
                    position=(p.x, p.y, round(p.z, 3)),
                    size=(p.w, p.d, p.h),
                    yaw=p.yaw,
                    status="observed",
                )
            )
    metadata: dict = {"source": "synth", "seed": seed, "index": int(index)}
    metadata["generator_version"] = GENERATOR_VERSION
    return SceneGraph(
        building=Building(id="B0", name=scene_name(index)),
        rooms=rooms,
        connections=connections,
        objects=objects,
        metadata=metadata,
    )


def _scene_at(job: tuple[int, int]) -> SceneGraph:
    seed, index = job
    return generate_scene(scene_rng(seed, index), index=index, seed=seed)


def generate_scenes(n: int, seed: int, start: int = 0, workers: int = 1) -> Iterator[SceneGraph]:
    """Scenes ``start .. start + n - 1`` of the run with ``seed`` (each from ``(seed, i)``).

    ``workers > 1`` draws them in that many processes; the scenes (and their order) are the
    same as with one.
    """
    jobs = [(int(seed), i) for i in range(start, start + n)]
    if workers <= 1 or n < 2:
        for job in jobs:
            yield _scene_at(job)
        return
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(workers) as pool:
        yield from pool.imap(_scene_at, jobs, chunksize=8)
