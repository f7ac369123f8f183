"""Markdown table of `benchmarks/rooms_quality.py` results (one row per quality.json).

Usage: .venv/bin/python -m benchmarks.rooms_table NAME=runs/q1/quality.json NAME2=...
"""

from __future__ import annotations

import argparse
import json

COLUMNS = [
    ("rooms_per_scene", "rooms / scene"),
    ("connections_per_scene", "conn. / scene"),
    ("fid", "FID"),
    ("kid", "KID x0.001"),
    ("degree_mmd", "Degree MMD x0.01"),
    ("clustering_mmd", "Clust. MMD x0.01"),
    ("iou", "Room IoU %"),
    ("dist_connected", "Dist. conn. m"),
    ("label_kl", "Label KL x0.01"),
    ("edge_l1", "Edge L1"),
    ("edge_l2", "Edge L2"),
    ("room_count_kl", "Count KL x0.01"),
]


def cell(value) -> str:
    if value is None:
        return "-"
    return f"{value:.3f}" if abs(value) < 10 else f"{value:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", metavar="NAME=QUALITY_JSON")
    args = ap.parse_args()
    print("| run | " + " | ".join(c for _, c in COLUMNS) + " |")
    print("|---" * (len(COLUMNS) + 1) + "|")
    for arg in args.runs:
        name, path = arg.split("=", 1)
        q = json.load(open(path))
        vals = {**q.get("metrics", {}), **q}
        print(f"| {name} | " + " | ".join(cell(vals.get(k)) for k, _ in COLUMNS) + " |")


if __name__ == "__main__":
    main()
