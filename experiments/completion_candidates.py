"""Best-of-K completion: which rule picks the best of K candidate completions (a measurement).

Completes each of the first ``--n`` inputs of ``MASKED/partial`` K times with the default
completion (``Completer(method="diffusion")``, room layer only, K rows per input in one network
batch), writes every candidate to ``OUT/candidates/NAME__cJ.json``, then keeps one candidate
per input by each rule of ``--rules`` and evaluates the kept set against the full scenes with
``evaluate --partial --truth`` (FID and KID, the other paper metrics, accuracy against the
truth). The rules:

* ``first``: candidate 0 (what K = 1 gives, with these seeds);
* ``compact``: the shipped best-of-K rule (:func:`sgpredict.rooms.candidates.pick_candidate`,
  the footprint's compactness ranked among the model's samples with as many rooms);
* ``max-compact``: the plainly most compact footprint;
* ``consensus``: the candidate whose footprint (union of its rooms) has the largest mean IoU
  with the other candidates' (a minimum-Bayes-risk choice for footprint IoU);
* ``label-consensus``: the same with the IoU taken per room category, summed over categories;
* ``median-count``: among the candidates whose room count is the median of the K counts (the
  lower median for even K), the ``consensus`` one (a minimum-Bayes-risk choice for the
  absolute room-count error first, then for footprint IoU);
* ``median-first``: the first candidate whose room count is that median (``complete
  --selection count``, which counts the network's non-empty slots instead, before decoding
  any candidate);
* ``reference``: among the candidates within one room of that median, the one whose
  footprint has the largest IoU with the reference footprint of the input (the training
  layout that best fits its observed rooms, aligned to them: the retrieval index of the
  checkpoint folder). The default of ``complete`` makes this choice from a footprint
  estimated before decoding;
* ``oracle``: the candidate whose footprint has the largest IoU with the true building. It
  looks at the full scene: an upper bound of what any rule could keep, not a rule.

The consensus rules need at least 3 candidates (with 2 both agree equally) and are skipped
for smaller k. Apart from ``oracle`` no rule looks at the full scenes.

``--k`` evaluates the rules on the first k candidates only (several values: one row each).

Usage:
    .venv/bin/python -m experiments.completion_candidates --masked runs/val_masked --n 256 \\
        --candidates 4 --k 2,3,4 --out runs/cand
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import shapely
import torch

from sgpredict.geometry.footprint import footprint_compactness
from sgpredict.geometry.polygons import to_shapely
from sgpredict.io.json import dump_scene, load_scene
from sgpredict.metrics.report import EvaluateOptions, evaluate, table_values
from sgpredict.pipeline import Completer
from sgpredict.rooms.candidates import (
    CandidateCalibration,
    footprint_agreement_candidate,
    median_count_candidate,
    pick_candidate,
)
from sgpredict.schema import SceneGraph


def _region(scene: SceneGraph, label: str | None = None):
    geoms = [
        to_shapely(np.asarray(r.polygon, dtype=np.float64)).buffer(0)
        for r in scene.rooms
        if label is None or r.label == label
    ]
    return shapely.union_all(geoms) if geoms else shapely.Polygon()


def _iou(a, b) -> float:
    union = a.union(b).area
    return a.intersection(b).area / union if union > 0 else 1.0


def _label_iou(a: SceneGraph, b: SceneGraph) -> float:
    inter = union = 0.0
    for label in {r.label for r in a.rooms} | {r.label for r in b.rooms}:
        ra, rb = _region(a, label), _region(b, label)
        inter += ra.intersection(rb).area
        union += ra.union(rb).area
    return inter / union if union > 0 else 1.0


def _mean_agreement(cands: Sequence[SceneGraph], agree: Callable) -> np.ndarray:
    k = len(cands)
    m = np.ones((k, k))
    for i in range(k):
        for j in range(i + 1, k):
            m[i, j] = m[j, i] = agree(cands[i], cands[j])
    return (m.sum(axis=1) - 1.0) / max(k - 1, 1)


def choose(
    rule: str,
    cands: Sequence[SceneGraph],
    calibration: CandidateCalibration | None,
    reference=None,
    truth: SceneGraph | None = None,
) -> int:
    """Index of the candidate ``rule`` keeps (``reference``: the input's reference footprint;
    ``truth``: its full scene, for ``oracle`` only)."""
    if rule == "first" or len(cands) == 1:
        return 0
    if rule == "compact":
        return int(pick_candidate(cands, calibration).metadata["room_predictor"]["candidates"]
                   ["chosen"])  # fmt: skip
    if rule == "max-compact":
        comp = [footprint_compactness([np.asarray(r.polygon) for r in c.rooms]) for c in cands]
        return int(np.argmax(comp))
    if rule == "consensus":
        regions = [_region(c) for c in cands]
        return int(np.argmax(_mean_agreement(regions, _iou)))
    if rule == "label-consensus":
        return int(np.argmax(_mean_agreement(cands, _label_iou)))
    if rule == "median-count":
        counts = np.array([len(c.rooms) for c in cands])
        median = np.sort(counts)[(len(counts) - 1) // 2]
        agreement = _mean_agreement([_region(c) for c in cands], _iou)
        return int(np.argmax(np.where(counts == median, agreement, -np.inf)))
    if rule == "median-first":
        return median_count_candidate([len(c.rooms) for c in cands])
    if rule == "reference":
        if reference is None:
            return median_count_candidate([len(c.rooms) for c in cands])
        j, _ = footprint_agreement_candidate(
            [_region(c) for c in cands], reference, [len(c.rooms) for c in cands]
        )
        return j
    if rule == "oracle":
        assert truth is not None
        true_region = _region(truth)
        return int(np.argmax([_iou(_region(c), true_region) for c in cands]))
    raise SystemExit(f"unknown rule {rule!r}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--masked", type=Path, required=True)
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--candidates", type=int, default=4)
    ap.add_argument("--k", default="4", help="comma-separated candidate counts to evaluate")
    ap.add_argument("--rules", default="first,compact,max-compact,consensus,label-consensus")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=None, help="reverse steps (default: complete's)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--checkpoints", type=Path, default=None, help="default: the bundled ones")
    ap.add_argument("--frame", choices=["reference", "seen"], default=None,
                    help="default: the room model's own (Completer.frame)")  # fmt: skip
    ap.add_argument("--footprint-prior", choices=["guide", "bound", "off"], default=None,
                    help="default: guide (Completer.footprint_prior)")  # fmt: skip
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--reuse", action="store_true", help="keep candidates already written")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    files = sorted((args.masked / "partial").glob("*.json"))[: args.n]
    K = args.candidates
    cand_dir = args.out / "candidates"
    cand_dir.mkdir(parents=True, exist_ok=True)
    completer = Completer(
        method="diffusion", with_objects=False, candidates=1, steps=args.steps,
        checkpoints=args.checkpoints, frame=args.frame, footprint_prior=args.footprint_prior,
    )  # fmt: skip
    per_batch = max(1, 64 // K)
    t0 = time.perf_counter()
    for b, start in enumerate(range(0, len(files), per_batch)):
        chunk = files[start : start + per_batch]
        if args.reuse and all((cand_dir / f"{f.stem}__c{K - 1}.json").exists() for f in chunk):
            continue
        scenes = [load_scene(f) for f in chunk]
        rows = [s for s in scenes for _ in range(K)]  # K rows per input
        done = completer.complete_many(rows, seed=1000 * args.seed + b)
        for i, f in enumerate(chunk):
            for j in range(K):
                dump_scene(done[i * K + j], cand_dir / f"{f.stem}__c{j}.json")
    print(f"candidates: {time.perf_counter() - t0:.1f} s")
    full_dir, partial_dir = args.out / "full", args.out / "partial"
    for d, src in ((full_dir, args.masked / "full"), (partial_dir, args.masked / "partial")):
        d.mkdir(parents=True, exist_ok=True)
        for f in files:
            link = d / f.name
            if not link.exists():
                os.symlink((src / f.name).resolve(), link)
    calibration = completer.rooms.calibration
    references: dict = {}  # input -> its reference footprint (computed once)
    options = EvaluateOptions(fid=True, seed=0)
    results = {}
    for k in (int(x) for x in args.k.split(",")):
        for rule in args.rules.split(","):
            needs_three = rule.endswith(("consensus", "median-count", "median-first", "reference"))
            if (k == 1 and rule != "first") or (k < 3 and needs_three):
                continue
            gen_dir = args.out / f"k{k}_{rule}"
            gen_dir.mkdir(parents=True, exist_ok=True)
            counts = []
            for f in files:
                cands = [load_scene(cand_dir / f"{f.stem}__c{j}.json") for j in range(k)]
                reference = truth = None
                if rule == "reference":
                    reference = references.setdefault(
                        f.stem, completer.rooms.reference.reference_footprint(load_scene(f))
                    )
                if rule == "oracle":
                    truth = load_scene(full_dir / f.name)
                j = choose(rule, cands, calibration, reference, truth)
                counts.append(len(cands[j].rooms))
                target = gen_dir / f.name
                if target.is_symlink() or target.exists():
                    target.unlink()
                os.symlink((cand_dir / f"{f.stem}__c{j}.json").resolve(), target)
            report = evaluate(str(full_dir), str(gen_dir), options, partial_path=str(partial_dir),
                              truth_path=str(full_dir))  # fmt: skip
            values = table_values(report)
            acc = {key: v["mean"] for key, v in report["accuracy"]["figures"].items()}
            results[f"k{k}_{rule}"] = {"metrics": values, "accuracy": acc,
                                       "rooms": float(np.mean(counts))}  # fmt: skip
            print(json.dumps({"k": k, "rule": rule, **results[f"k{k}_{rule}"]}, default=str))
    (args.out / "results.json").write_text(json.dumps(results, indent=1, default=str) + "\n")


if __name__ == "__main__":
    main()
