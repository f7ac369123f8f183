"""Calibration: statistics of synthetic apartments next to the real 3D-FRONT houses.

Prints the Markdown table kept in docs/data.md.

    .venv/bin/python -m experiments.calibrate                 # 1000 fresh scenes, seed 0
    .venv/bin/python -m experiments.calibrate --src data/synth/val.jsonl
    .venv/bin/python -m experiments.calibrate --front3d /work/shared/data/3dfront --json

The real houses are read with sgpredict.io.front3d.load_front3d (all of them, including any the
paper's filters would drop: this is about room statistics, not training data).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sgpredict.data.stats import comparison_table, dataset_stats
from sgpredict.data.synth import generate_scenes
from sgpredict.io.json import load_scenes

DEFAULT_FRONT3D = Path(__file__).resolve().parents[2] / "shared" / "data" / "3dfront"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", help="synthetic scenes (folder or .jsonl); default: generate")
    ap.add_argument("-n", type=int, default=1000, help="scenes to generate (without --src)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--front3d", default=str(DEFAULT_FRONT3D), help="folder of 3D-FRONT JSON")
    ap.add_argument("--json", action="store_true", help="print both summaries as JSON")
    args = ap.parse_args()

    from sgpredict.io.front3d import load_front3d

    houses = sorted(Path(args.front3d).glob("*.json"))
    if not houses:
        print(f"no 3D-FRONT houses in {args.front3d}", file=sys.stderr)
        return 2
    real = dataset_stats(load_front3d(h) for h in houses)
    if args.src:
        synth = dataset_stats(scene for _, scene in load_scenes(args.src))
    else:
        synth = dataset_stats(generate_scenes(args.n, args.seed))
    if args.json:
        print(json.dumps({"synthetic": synth, "front3d": real}, indent=1))
    else:
        print(comparison_table(synth, real, "synthetic", f"3D-FRONT ({len(houses)} houses)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
