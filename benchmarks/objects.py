"""Time the object layer: furnish one empty room and an empty 10-room scene.

Uses the bundled checkpoint (checkpoints/objects.pt) unless --checkpoint is given, and the
checkpoint's default number of reverse steps unless --steps is given (several may be listed).
Prints the median wall time of --repeat runs after one warm-up run, and the median CPU time of
the process over the same runs (``time.process_time``: with one torch thread, what the run
costs when it has a core to itself; on a machine shared with other jobs the wall time is
longer).

Run: .venv/bin/python benchmarks/objects.py [--threads 1] [--steps 50 100]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from sgpredict.objects.predictor import ObjectPredictor
from sgpredict.objects.toy import toy_scene


def _median_time(fn, repeat: int) -> tuple[float, float]:
    """(median wall seconds, median CPU seconds of this process) over ``repeat`` runs."""
    fn()  # warm-up
    wall, cpu = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=None, help="default: checkpoints/objects.pt")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--steps", type=int, nargs="*", default=None, help="reverse steps")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    torch.set_num_threads(args.threads)
    predictor = ObjectPredictor.from_checkpoint(args.checkpoint)
    default_steps = predictor.model.cfg.sample_steps
    one_room = toy_scene(1, seed=0, furnished=False)
    ten_rooms = toy_scene(10, seed=0, furnished=False)
    params = predictor.model.denoiser.num_parameters()
    print(
        f"object layer: {params:,} parameters, torch threads {args.threads}, "
        f"median of {args.repeat} runs (after a warm-up)"
    )
    for steps in args.steps or [default_steps]:
        t1 = _median_time(lambda s=steps: predictor.furnish(one_room, seed=0, steps=s), args.repeat)
        t10 = _median_time(
            lambda s=steps: predictor.furnish(ten_rooms, seed=0, steps=s), args.repeat
        )
        n10 = len(predictor.furnish(ten_rooms, seed=0, steps=steps).objects)
        print(
            f"steps {steps:4d}: one room {t1[0] * 1000:7.1f} ms (CPU {t1[1] * 1000:6.1f} ms) | "
            f"10-room scene {t10[0] * 1000:7.1f} ms (CPU {t10[1] * 1000:6.1f} ms, {n10} objects)"
        )


if __name__ == "__main__":
    main()
