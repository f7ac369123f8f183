"""Training cost of the conditional room denoiser against the unconditional one.

Times, on this machine with one torch thread and batch 64, interleaved so both see the same
load:

* the data path: the unconditional collate (rotation + slot order) and the conditional one
  (plus a drawn observation, its frame and its tensors), per batch;
* a full training step (collate + loss + backward + Adam) of each model at the size of
  configs/rooms_cond.toml.

Needs the encoded training scenes and their observation pool (written by ``sgpredict train
rooms --config configs/rooms_cond.toml`` into its ``--out`` folder; pass it as ``--run``).

Usage:
    .venv/bin/python benchmarks/rooms_cond_speed.py --run runs/rooms_cond [--reps 20]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from sgpredict.checkpoints import sha256_file
from sgpredict.rooms.checkpoint import load_shape_codec
from sgpredict.rooms.data import (
    MaskingOptions,
    attach_pool,
    batch_from_dict,
    load_encoded,
    make_collate,
    make_conditional_collate,
    observation_from_dict,
)
from sgpredict.rooms.model import RoomDiffusion
from sgpredict.rooms.train import RoomsTrainConfig
from sgpredict.rooms.variants import get_variant
from sgpredict.train.config import load_config


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", type=Path, required=True, help="folder holding the caches")
    ap.add_argument("--data", type=Path, default=Path("data/synth"))
    ap.add_argument("--config", type=Path, default=Path("configs/rooms_cond.toml"))
    ap.add_argument("--reps", type=int, default=20)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = load_config(args.config, RoomsTrainConfig)
    ae = Path("checkpoints/shape_ae.pt")
    codec = load_shape_codec(ae)
    items, _ = load_encoded(args.data / "train.jsonl", codec, sha256_file(ae), args.run)
    mk = cfg.masking
    attach_pool(args.data / "train.jsonl", items, args.run, seed=mk.pool_seed,
                patches=mk.pool_patches, walks=mk.pool_walks)  # fmt: skip
    m = cfg.model
    collates = {
        "unconditional": make_collate(m.max_rooms),
        "conditional": make_conditional_collate(m.max_rooms, MaskingOptions()),
    }
    models = {
        name: RoomDiffusion(
            get_variant(m.variant), latent_dim=32, max_rooms=m.max_rooms, num_steps=m.num_steps,
            net=m.net.model_dump(), x0_loss_weight=m.x0_loss_weight,
            geometry_target=m.geometry_target, geometry_snr_clip=m.geometry_snr_clip,
            pairwise_geometry=m.pairwise_geometry, observation=name == "conditional",
        )
        for name in collates
    }  # fmt: skip
    opts = {k: torch.optim.Adam(v.parameters(), lr=1e-4) for k, v in models.items()}
    B = cfg.train.batch_size
    times: dict[str, list[float]] = {f"{k} {w}": [] for k in collates for w in ("collate", "step")}
    for rep in range(args.reps):
        for name, collate in collates.items():
            rng = np.random.default_rng(rep)
            idx = rng.choice(len(items), B, replace=False)
            t0 = time.perf_counter()
            batch = collate([items[i] for i in idx], rng)
            t1 = time.perf_counter()
            g = torch.Generator().manual_seed(rep)
            loss = models[name](batch_from_dict(batch), g, observation_from_dict(batch))
            opts[name].zero_grad()
            loss.backward()
            opts[name].step()
            t2 = time.perf_counter()
            if rep > 0:  # the first is a warm-up
                times[f"{name} collate"].append(t1 - t0)
                times[f"{name} step"].append(t2 - t0)
    for key, vals in times.items():
        med = float(np.median(vals))
        extra = f"  = {1.0 / med:.2f} steps/s" if key.endswith("step") else ""
        print(f"{key:28s} median {1000 * med:8.1f} ms over {len(vals)}{extra}")


if __name__ == "__main__":
    main()
