"""Print the object-layer results tables (markdown) from ``sgpredict evaluate`` JSON reports.

Reads ``report_<set>_<method>.json`` files (written with ``sgpredict evaluate ... --layer
objects --json -o``) and ``summary.json`` (from benchmarks/objects_eval.py) in --dir, and prints
one markdown table per reference set, a row per method, so docs/results.md quotes the numbers
exactly as measured.

Run: .venv/bin/python benchmarks/objects_report.py --dir runs/objects_eval
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

COLUMNS = (
    ("fid", "FID", 1.0, "{:.1f}"),
    ("kid", "KID x1e-3", 1e-3, "{:.2f}"),
    ("category_kl", "category KL", 1.0, "{:.3f}"),
    ("objects_per_room", "objects/room", 1.0, "{:.2f}"),
    ("objects_per_room_kl", "objects/room KL", 1.0, "{:.3f}"),
    ("outside_share", "outside room %", 1e-2, "{:.1f}"),
    ("object_iou", "pairwise 3D IoU %", 1e-2, "{:.2f}"),
)
SETS = {
    "synth": "synthetic test rooms",
    "front3d": "real 3D-FRONT rooms with real objects",
    "front3d_all": "all labelled rooms of the real 3D-FRONT houses",
}
METHODS = {
    "oracle": "oracle (real objects of other rooms)",
    "model": "diffusion model (bundled checkpoint)",
    "baseline": "frequency baseline",
}


def _cell(entry: dict | None, scale: float, fmt: str, std: bool = False) -> str:
    if entry is None or not entry.get("available") or entry.get("value") is None:
        return "n/a"
    text = fmt.format(entry["value"] / scale)
    if std and entry.get("std") is not None:
        text += " ± " + fmt.format(entry["std"] / scale)
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", default="runs/objects_eval")
    args = parser.parse_args()
    folder = Path(args.dir)
    for key, title in SETS.items():
        rows = []
        ref_row = None
        for method, label in METHODS.items():
            path = folder / f"report_{key}_{method}.json"
            if not path.is_file():
                continue
            report = json.loads(path.read_text())
            m = report["metrics"]
            cells = [_cell(m.get(k), s, f, std=(k == "kid")) for k, _, s, f in COLUMNS]
            rows.append(f"| {label} | " + " | ".join(cells) + " |")
            if ref_row is None:
                ref_cells = []
                for k, _, s, f in COLUMNS:
                    e = m.get(k) or {}
                    v = e.get("reference_value")
                    ref_cells.append("-" if v is None else f.format(v / s))
                ref_row = "| reference (the rooms' real objects) | " + " | ".join(ref_cells) + " |"
                rooms = report["protocol"].get("objects", {}).get("rooms", {})
                rendered = report["protocol"].get("render", {}).get("rooms_rendered", {})
                if not (m.get("fid") or {}).get("available"):
                    rendered = {}
        if not rows:
            continue
        print(f"### {title}\n")
        print(
            f"reference rooms: {rooms.get('reference')}; rooms rendered per set for FID/KID: "
            f"{rendered.get('reference', 'none (--no-fid)') if rendered else 'none (--no-fid)'}\n"
        )
        print("| method | " + " | ".join(c[1] for c in COLUMNS) + " |")
        print("|---" * (len(COLUMNS) + 1) + "|")
        print(ref_row)
        for row in rows:
            print(row)
        print()
    summary = folder / "summary.json"
    if summary.is_file():
        print("```json")
        print(summary.read_text().strip())
        print("```")


if __name__ == "__main__":
    main()
