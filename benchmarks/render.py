"""Time the pixel-exact ``layout`` render of a 20-room scene.

Run: .venv/bin/python benchmarks/render.py
"""

from __future__ import annotations

import statistics
import time

from sgpredict.render import render_png
from sgpredict.render.layout import render_layout
from sgpredict.schema import Room, SceneGraph
from sgpredict.vocab import ROOM_LABELS


def twenty_room_scene() -> SceneGraph:
    rooms = []
    for i in range(20):
        x, y = (i % 5) * 2.4 - 6, (i // 5) * 3.0 - 6
        rooms.append(
            Room(
                id=f"R{i}",
                label=ROOM_LABELS[i % len(ROOM_LABELS)],
                polygon=[
                    (x, y),
                    (x + 2.4, y),
                    (x + 2.4, y + 1.5),
                    (x + 1.2, y + 1.5),
                    (x + 1.2, y + 3.0),
                    (x, y + 3.0),
                ],
            )
        )
    return SceneGraph(rooms=rooms)


def main() -> None:
    scene = twenty_room_scene()
    for name, fn in (
        ("layout image", lambda: render_layout(scene)),
        ("layout PNG bytes", lambda: render_png(scene, "layout")),
        ("overlay PNG bytes", lambda: render_png(scene, "overlay")),
    ):
        fn()
        times = []
        for _ in range(200):
            t0 = time.perf_counter()
            fn()
            times.append((time.perf_counter() - t0) * 1000)
        times.sort()
        print(
            f"{name:18s} 20 rooms: median {statistics.median(times):.2f} ms, "
            f"p95 {times[int(0.95 * len(times))]:.2f} ms, max {times[-1]:.2f} ms"
        )


if __name__ == "__main__":
    main()
