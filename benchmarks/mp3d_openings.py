"""How well the Matterport3D open-passage rule agrees with the house's door objects.

For every pair of rooms on a level whose outlines come within ``OPEN_MAX_GAP`` of each other,
prints: whether a door object joins them, the longest stretch where the outlines run alongside
(outlines only), the longest such stretch with no wall mesh segment between them, and whether
the import joins them. Then the summary figures:

* door recall: of the pairs that door objects join, how many the boundary rule finds on its
  own (outlines only, at ``MIN_OPENING_LENGTH``), and how many show a wall-free gap of a
  doorway's width (``--door-gap``, default 0.4 m) in the wall mesh;
* what the rule adds: the pairs joined by an open passage (to be judged plausible or not on a
  render, e.g. ``sgpredict render OUT.json --style graph``).

Usage:
    .venv/bin/python benchmarks/mp3d_openings.py ../shared/data/mp3d/17DRP5sb8fy.house
"""

from __future__ import annotations

import argparse
from pathlib import Path

from shapely.geometry import Polygon

from sgpredict.io import mp3d


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("house", type=Path)
    parser.add_argument("--door-gap", type=float, default=0.4, help="doorway-sized gap (m)")
    args = parser.parse_args()
    text = args.house.read_text()
    rec, _ = mp3d._parse_records(text, str(args.house))
    walls = mp3d.wall_boxes(rec)
    levels = mp3d._import_rooms(rec)
    mp3d._portal_edges(rec, levels)
    mp3d._door_edges(rec, levels)
    scenes = {s.metadata["level"]: s for s in mp3d.parse_mp3d(text, str(args.house))}
    limit = mp3d.MIN_OPENING_LENGTH
    for lv, lvl in sorted(levels.items()):
        labels = {r.id: r.label for r in lvl.rooms}
        shapes = {r.id: Polygon(r.polygon) for r in lvl.rooms}
        joined = {frozenset((c.source, c.target)) for c in scenes[lv].connections}
        print(f"level {lv}: {len(lvl.rooms)} rooms, {len(lvl.edges)} door/portal pairs")
        print(f"{'pair':>8} {'labels':<28} {'door':>4} {'outline m':>9} {'no-wall m':>9} joined")
        rows = []
        ids = list(shapes)
        for i, a in enumerate(ids):
            for b in ids[i + 1 :]:
                if shapes[a].distance(shapes[b]) > mp3d.OPEN_MAX_GAP:
                    continue
                along = min(
                    mp3d.open_boundary_run(shapes[a], shapes[b]),
                    mp3d.open_boundary_run(shapes[b], shapes[a]),
                )
                free = min(
                    mp3d.open_boundary_run(shapes[a], shapes[b], walls),
                    mp3d.open_boundary_run(shapes[b], shapes[a], walls),
                )
                key = frozenset((a, b))
                door = key in lvl.edges
                rows.append((key, door, along, free))
                pair = f"{a}-{b}"
                names = f"{labels[a]}-{labels[b]}"
                mark = "yes" if key in joined else "-"
                print(f"{pair:>8} {names:<28} {'yes' if door else '-':>4} {along:9.2f} "
                      f"{free:9.2f} {mark}")  # fmt: skip
        doors = [r for r in rows if r[1]]
        outline_found = sum(r[2] >= limit for r in doors)
        gap_found = sum(r[3] >= args.door_gap for r in doors)
        outline_extra = [r for r in rows if not r[1] and r[2] >= limit]
        added = [r for r in rows if not r[1] and r[0] in joined]
        print(
            f"door pairs: {len(doors)}; found by the outline-only rule (>= {limit:g} m): "
            f"{outline_found}/{len(doors)}; with a wall-free gap >= {args.door_gap:g} m: "
            f"{gap_found}/{len(doors)}"
        )
        print(f"outline-only rule would add {len(outline_extra)} pair(s) without a door")
        print(
            f"wall-aware rule adds {len(added)} pair(s): "
            + ", ".join("-".join(sorted(r[0], key=lambda x: int(x[1:]))) for r in added)
        )
        groups = mp3d.room_groups(scenes[lv].rooms, scenes[lv].connections)
        print(f"connected groups after import: {len(groups)}")


if __name__ == "__main__":
    main()
