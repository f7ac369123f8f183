"""How far a completion frame's centre lies from the centre of the whole building.

For each of the first ``--n`` inputs of ``MASKED/partial`` that has a partly seen room, the
distance (metres) from the bounding-box centre of its full scene (``MASKED/full``: the frame
the room model is trained on for generation) to the centre of each completion frame
(:data:`sgpredict.rooms.conditioning.FRAMES`):

* ``seen``: the bounding-box centre of the input's rooms;
* ``reference``: the bounding-box centre of its reference footprint (the best-aligned layout
  of the retrieval index among the ``--max-candidates`` best-covering training scenes, with
  the input's rooms; the product's ``REFERENCE_RETRIEVAL_CANDIDATES``).

Printed: the median, mean and 90th percentile of each, and the per-axis standard deviation of
the reference frame's error (what ``configs/rooms_frame.toml``'s ``frame_error`` stands for).

Usage:
    .venv/bin/python -m experiments.frame_error --masked runs/val_masked --n 300
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sgpredict.baselines.retrieval import RetrievalCompleter, RetrievalIndex
from sgpredict.io.json import load_scene
from sgpredict.pipeline import REFERENCE_RETRIEVAL_CANDIDATES
from sgpredict.rooms.conditioning import frame_origin
from sgpredict.rooms.encoding import scene_origin

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--masked", type=Path, required=True)
    parser.add_argument("--n", type=int, default=300)
    parser.add_argument("--max-candidates", type=int, default=REFERENCE_RETRIEVAL_CANDIDATES)
    parser.add_argument(
        "--index", type=Path, default=ROOT / "checkpoints" / "retrieval_index.jsonl.gz"
    )
    args = parser.parse_args()
    retrieval = RetrievalCompleter(RetrievalIndex.load(args.index), args.max_candidates)
    errors: dict[str, list[np.ndarray]] = {"seen": [], "reference": []}
    for path in sorted((args.masked / "partial").glob("*.json"))[: args.n]:
        partial = load_scene(path)
        full = load_scene(args.masked / "full" / path.name)
        building = scene_origin([np.asarray(r.polygon, dtype=np.float64) for r in full.rooms])
        reference = frame_origin(partial, retrieval.reference_footprint(partial))
        if reference is None:  # no partly seen room: both frames are the seen one
            continue
        seen = scene_origin([np.asarray(r.polygon, dtype=np.float64) for r in partial.rooms])
        errors["seen"].append(seen - building)
        errors["reference"].append(reference - building)
    print(f"inputs with a partly seen room: {len(errors['seen'])}")
    for name, values in errors.items():
        e = np.array(values)  # (I, 2)
        d = np.linalg.norm(e, axis=1)
        print(f"{name}: median {np.median(d):.2f} m, mean {d.mean():.2f} m, "
              f"90th percentile {np.quantile(d, 0.9):.2f} m, per-axis s.d. "
              f"{e[:, 0].std():.2f} / {e[:, 1].std():.2f} m")  # fmt: skip


if __name__ == "__main__":
    main()
