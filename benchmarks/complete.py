"""Latency and throughput of `sgpredict complete` (rooms, objects and post-processing).

Completes N partial scenes of the masked synthetic test split one at a time, as a user would
(one scene per call, with `complete`'s defaults unless flags say otherwise: best of 3
candidates chosen by footprint, one torch thread), and prints per-scene latency (p50, p95,
max) and the throughput.

Run: .venv/bin/python benchmarks/complete.py --n 1024 [--method diffusion] [--candidates K]
[--selection footprint|count]
(needs data/synth/test_masked from `sgpredict data mask`, and the bundled checkpoints)
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch

from sgpredict.io.json import load_scene
from sgpredict.pipeline import Completer

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--partial", type=Path, default=REPO / "data/synth/test_masked/partial")
    parser.add_argument("--n", type=int, default=1024)
    parser.add_argument("--method", default="diffusion", choices=["diffusion", "retrieval"])
    parser.add_argument("--no-objects", action="store_true")
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument(
        "--candidates",
        type=int,
        default=None,
        help="diffusion: best-of-K (complete --candidates; default the predictor's)",
    )
    parser.add_argument(
        "--selection",
        default=None,
        choices=["footprint", "count"],
        help="diffusion: which candidate is kept (complete --selection; default footprint)",
    )
    parser.add_argument(
        "--threads", type=int, default=None, help="torch CPU threads (default: complete's, 1)"
    )
    parser.add_argument(
        "--footprint-prior",
        default=None,
        choices=["guide", "bound", "off"],
        help="diffusion: complete --footprint-prior (default guide)",
    )
    parser.add_argument("--checkpoints", type=Path, default=None)
    args = parser.parse_args()
    files = sorted(args.partial.glob("*.json"))[: args.n]
    if not files:
        raise SystemExit(f"no partial scenes in {args.partial}: run `sgpredict data mask` first")
    completer = Completer(
        method=args.method,
        checkpoints=args.checkpoints,
        with_objects=not args.no_objects,
        steps=args.steps,
        candidates=args.candidates,
        selection=args.selection if args.method == "diffusion" else None,
        footprint_prior=args.footprint_prior if args.method == "diffusion" else None,
        **({} if args.threads is None else {"threads": args.threads}),
    )
    t_load = time.perf_counter()
    completer.rooms  # noqa: B018  load the models before timing
    if not args.no_objects:
        completer.objects  # noqa: B018
    print(f"models loaded in {time.perf_counter() - t_load:.2f} s")
    latencies = []
    rooms = objects = 0
    t0 = time.perf_counter()
    for i, f in enumerate(files):
        scene = load_scene(f)
        t = time.perf_counter()
        (result,) = completer.complete(scene, num_samples=1, seed=i)
        latencies.append(time.perf_counter() - t)
        rooms += len(result.rooms)
        objects += len(result.objects)
    total = time.perf_counter() - t0
    latencies.sort()
    p = lambda q: latencies[min(len(latencies) - 1, int(q * len(latencies)))]  # noqa: E731
    print(
        f"method={args.method} objects={not args.no_objects} steps={args.steps or 'default'} "
        f"candidates={args.candidates} selection={args.selection} "
        f"threads={torch.get_num_threads()} scenes={len(files)}"
    )
    print(
        f"latency per scene: p50 {statistics.median(latencies):.3f} s, p95 {p(0.95):.3f} s, "
        f"max {latencies[-1]:.3f} s"
    )
    print(
        f"throughput: {len(files)} scenes in {total:.1f} s ({len(files) / total:.2f} scenes/s); "
        f"mean {rooms / len(files):.1f} rooms and {objects / len(files):.1f} objects per scene"
    )


if __name__ == "__main__":
    main()
