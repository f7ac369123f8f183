"""Generator speed: synthetic scenes per second (plans and furniture), on this machine.

    .venv/bin/python benchmarks/synth.py            # 300 scenes, seed 0
    .venv/bin/python benchmarks/synth.py -n 1000

Prints scenes/s for the whole scene and for the floor plan alone, the CPU time per scene (single
process) and the wall time 5,000 scenes would take. The 1-minute system load is printed
next to the figures (other processes slow a run).
"""

from __future__ import annotations

import argparse
import os
import time

from sgpredict.data.layout import sample_plan
from sgpredict.data.synth import generate_scenes, scene_rng
from sgpredict.io.json import dumps_scene


def main() -> int:
    ap = argparse.ArgumentParser(description="synthetic generator speed")
    ap.add_argument("-n", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1, help="processes for the scene timing")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    for i in range(args.n):
        sample_plan(scene_rng(args.seed, i))
    t_plan = time.perf_counter() - t0
    t0 = time.perf_counter()
    c0 = time.process_time()
    n_bytes = 0
    for scene in generate_scenes(args.n, args.seed, workers=args.workers):
        n_bytes += len(dumps_scene(scene))
    t_scene = time.perf_counter() - t0
    cpu = time.process_time() - c0  # this process only (not worker processes)
    per_scene = t_scene / args.n
    cpus = os.cpu_count()
    print(f"scenes: {args.n} (seed {args.seed}), 1-min system load {load:.1f} on {cpus} CPUs")
    print(f"floor plans only      : {args.n / t_plan:7.1f} plans/s")
    print(f"complete scenes + JSON, {args.workers} worker(s): {1 / per_scene:7.1f} scenes/s")
    if args.workers <= 1:
        print(f"CPU time per scene    : {1000 * cpu / args.n:.1f} ms (unaffected by other load)")
    print(f"5,000 scenes: {5000 * per_scene / 60:.1f} min; {n_bytes / args.n / 1024:.1f} KiB each")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
