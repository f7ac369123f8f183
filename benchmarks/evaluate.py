"""Benchmark of ``sgpredict evaluate``: time per metric, 1,024 vs 1,024 scenes.

Three phases on the same two sets (by default two disjoint blocks of 1,024 scenes of the
synthetic training split: scenes 0-1023 as reference, 1024-2047 as "generated"):

1. all metrics without FID/KID (goal: < 60 s);
2. with FID/KID and an empty feature cache (goal: < 10 min);
3. with FID/KID, the reference features cached and the generated ones not (goal: < 5 min).

Prints one line per metric and phase, and a JSON summary at the end.

Example: .venv/bin/python benchmarks/evaluate.py --n 1024 --threads 2
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from sgpredict.io.json import load_scenes
from sgpredict.metrics import fid as fidlib
from sgpredict.metrics.report import EvaluateOptions, evaluate, layout_protocol, scene_hash

REPO = Path(__file__).resolve().parents[1]


def first_n(path: Path, n: int, out: Path, skip: int = 0) -> int:
    """Write scenes ``skip .. skip + n - 1`` of ``path`` to the JSONL file ``out``; return the
    count."""
    lines = []
    for i, (_, scene) in enumerate(load_scenes(path)):
        if i < skip:
            continue
        lines.append(scene.model_dump_json())
        if len(lines) == n:
            break
    out.write_text("\n".join(lines) + "\n")
    return len(lines)


def show(phase: str, report: dict, wall: float) -> dict:
    t = report["timings_s"]
    print(f"\n== {phase}: wall {wall:.1f} s", flush=True)
    for key, value in t.items():
        print(f"  {key:28s} {value:9.2f} s")
    for key, entry in report["metrics"].items():
        v = entry["table_value"]
        shown = "n/a" if v is None else f"{v:.4f}"
        print(f"  {key:28s} {shown:>12s} {entry['table_unit']}")
    return {"wall_s": round(wall, 2), "timings_s": t}


def per_image(path: Path, k: int, threads: int | None, batch_size: int) -> int:
    """Seconds per image of render + Inception on the first ``k`` scenes of ``path``."""
    from sgpredict.render.layout import render_layout

    weights = fidlib.locate_weights()
    if not weights.available:
        print(f"no weights: {weights.reason}")
        return 1
    scenes = []
    for _, scene in load_scenes(path):
        scenes.append(scene)
        if len(scenes) == k:
            break
    ex = fidlib.InceptionExtractor(weights, batch_size=min(batch_size, k), threads=threads)
    t = time.perf_counter()
    ex.features(lambda i: render_layout(scenes[i]), len(scenes))
    wall = time.perf_counter() - t
    print(
        f"{len(scenes)} images, threads {threads}, batch {ex.batch_size}: {wall:.2f} s, "
        f"{wall / len(scenes):.3f} s/image (render {ex.render_s:.2f} s, "
        f"inception {ex.network_s:.2f} s); 1-min system load {os.getloadavg()[0]:.2f}"
    )
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default=str(REPO / "data/synth/train.jsonl"))
    ap.add_argument("--gen", default=str(REPO / "data/synth/train.jsonl"))
    ap.add_argument("--ref-skip", type=int, default=0, help="scenes of REF to skip first")
    ap.add_argument("--gen-skip", type=int, default=1024, help="scenes of GEN to skip first")
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--skip-fid", action="store_true", help="phase 1 only")
    ap.add_argument(
        "--per-image",
        type=int,
        default=0,
        metavar="K",
        help="only time the Inception pass on K layout renders (seconds per image) and exit",
    )
    args = ap.parse_args()

    if args.per_image:
        return per_image(Path(args.ref), args.per_image, args.threads, args.batch_size)
    with tempfile.TemporaryDirectory(prefix="sgpredict-bench-") as tmp:
        tmp = Path(tmp)
        n_ref = first_n(Path(args.ref), args.n, tmp / "ref.jsonl", args.ref_skip)
        n_gen = first_n(Path(args.gen), args.n, tmp / "gen.jsonl", args.gen_skip)
        print(
            f"reference: {n_ref} scenes of {args.ref} from #{args.ref_skip}; "
            f"generated: {n_gen} of {args.gen} from #{args.gen_skip}"
        )
        print(f"cores available: {len(os.sched_getaffinity(0))}; threads {args.threads}")
        summary = {"n_ref": n_ref, "n_gen": n_gen}

        t = time.perf_counter()
        rep = evaluate(tmp / "ref.jsonl", tmp / "gen.jsonl", EvaluateOptions(fid=False))
        summary["no_fid"] = show("1. all metrics without FID/KID", rep, time.perf_counter() - t)
        if args.skip_fid:
            print(json.dumps(summary))
            return 0

        weights = fidlib.locate_weights()
        if not weights.available:
            print(f"FID/KID phases skipped: {weights.reason}")
            print(json.dumps(summary))
            return 0
        cache = tmp / "cache"
        opts = EvaluateOptions(
            fid=True, cache_dir=cache, threads=args.threads, batch_size=args.batch_size
        )
        t = time.perf_counter()
        rep = evaluate(tmp / "ref.jsonl", tmp / "gen.jsonl", opts)
        summary["fid_cold"] = show("2. with FID/KID, empty cache", rep, time.perf_counter() - t)

        # Forget the generated set's features: only the reference features stay cached.
        gen_scenes = [s for _, s in load_scenes(tmp / "gen.jsonl")]
        key = fidlib.feature_cache_key(
            f"{layout_protocol(opts)}|weights={weights.sha256}", [scene_hash(s) for s in gen_scenes]
        )
        (cache / f"{key}.npy").unlink()
        t = time.perf_counter()
        rep = evaluate(tmp / "ref.jsonl", tmp / "gen.jsonl", opts)
        assert rep["protocol"]["features"]["reference_features_cached"] is True
        assert rep["protocol"]["features"]["generated_features_cached"] is False
        summary["fid_ref_cached"] = show(
            "3. with FID/KID, reference features cached", rep, time.perf_counter() - t
        )
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
