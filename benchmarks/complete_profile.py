"""Where the time of one `complete` call goes: cProfile of N completions, top entries.

Completes the first ``--n`` masked test inputs one at a time with the bundled models (after
one warm-up call) under cProfile and prints the entries with the largest cumulative time, so
the room network, the object layer and the room decoding can be told apart.

Run: .venv/bin/python benchmarks/complete_profile.py --n 24 --threads 1
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
from pathlib import Path

import torch

from sgpredict.io.json import load_scene
from sgpredict.pipeline import Completer

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--partial", type=Path, default=REPO / "data/synth/test_masked/partial")
    ap.add_argument("--n", type=int, default=24)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--top", type=int, default=40)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    files = sorted(args.partial.glob("*.json"))[: args.n + 1]
    if len(files) < 2:
        raise SystemExit(f"no partial scenes in {args.partial}: run `sgpredict data mask` first")
    completer = Completer(method="diffusion")
    completer.complete(load_scene(files[0]))  # warm-up: model loading, first calls
    profile = cProfile.Profile()
    profile.enable()
    for f in files[1:]:
        completer.complete(load_scene(f))
    profile.disable()
    print(f"{len(files) - 1} completions")
    pstats.Stats(profile).sort_stats("cumulative").print_stats(args.top)


if __name__ == "__main__":
    main()
