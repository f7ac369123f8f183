"""Completion with the reverse chain changed (a measurement, not a product option).

Runs ``benchmarks/exp_completion.py`` in this process with one or more of these changes
patched in for the run, every other argument passed through to it:

* ``--geometry-eta E``: the DDIM noise scale of the centres and shape codes in every reverse
  step (:meth:`sgpredict.rooms.model.RoomDiffusion.sample`, ``geometry_eta``; the product
  samples with 1, the ancestral DDPM step; 0 is the deterministic DDIM step, the sample
  nearest the mode of the geometry given the discrete parts);
* ``--label-temperature T`` / ``--edge-temperature T``: the network's label and edge logits
  divided by T before each reverse step (T < 1 sharpens p(x_0 | G_t) towards its mode);

Usage:
    .venv/bin/python -m experiments.sampling_variants --geometry-eta 0 -- synthetic \\
        --masked runs/val_masked --n 200 --threads 1 --methods diffusion --out runs/v200_eta0
"""

from __future__ import annotations

import argparse
import functools
import runpy
import sys
from pathlib import Path

from sgpredict.rooms import model

ROOT = Path(__file__).resolve().parents[1]


def patch_reverse_chain(geometry_eta: float, label_t: float, edge_t: float) -> None:
    """Sample with ``geometry_eta`` and the label / edge logits divided by their temperature."""
    sample = model.RoomDiffusion.sample
    denoise = model.RoomDiffusion._guided_denoise

    @functools.wraps(sample)
    def patched_sample(self, *args, **kwargs):
        kwargs.setdefault("geometry_eta", geometry_eta)
        return sample(self, *args, **kwargs)

    @functools.wraps(denoise)
    def patched_denoise(self, *args, **kwargs):
        labels, geometry, edges = denoise(self, *args, **kwargs)
        return labels / label_t, geometry, edges / edge_t

    model.RoomDiffusion.sample = patched_sample
    model.RoomDiffusion._guided_denoise = patched_denoise


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--geometry-eta", type=float, default=1.0)
    parser.add_argument("--label-temperature", type=float, default=1.0)
    parser.add_argument("--edge-temperature", type=float, default=1.0)
    parser.add_argument("rest", nargs=argparse.REMAINDER, help="-- then exp_completion's arguments")
    args = parser.parse_args()
    if args.label_temperature <= 0 or args.edge_temperature <= 0 or args.geometry_eta < 0:
        parser.error("temperatures must be > 0 and --geometry-eta >= 0")
    patch_reverse_chain(args.geometry_eta, args.label_temperature, args.edge_temperature)
    rest = args.rest[1:] if args.rest[:1] == ["--"] else args.rest
    sys.argv = ["exp_completion.py", *rest]
    runpy.run_path(str(ROOT / "benchmarks" / "exp_completion.py"), run_name="__main__")


if __name__ == "__main__":
    main()
