"""Room-layer cost on this machine: denoiser size, training steps per second, sampling time.

Prints, for the bundled room model (or a freshly initialised one of the configured size when
no checkpoint exists or ``--fresh`` is given):

* the denoiser's parameter count and layer sizes;
* training steps per second at batch 64 (synthetic slot batches, so no data is needed);
* network-only sampling time per scene at batch 1 and per batch of 64, for each number of
  reverse steps in ``--steps`` (respaced from T = 1000);
* with ``--guide``, the same with the default layout guidance
  (:data:`sgpredict.rooms.guidance.DEFAULT_GUIDANCE`);
* with ``--decode``, the end-to-end generate() time including shape decoding and
  post-processing (needs the shape autoencoder).

Usage:
    .venv/bin/python benchmarks/rooms.py [--threads 1] [--steps 1000 100 50] [--fresh] [--guide]
"""

from __future__ import annotations

import argparse
import time

import torch

from sgpredict.rooms.encoding import MAX_ROOMS, NUM_LABEL_CLASSES, SlotBatch
from sgpredict.rooms.model import RoomDiffusion
from sgpredict.rooms.train import RoomNetConfig
from sgpredict.rooms.variants import get_variant


def synthetic_batch(B: int, D: int, n_rooms: int = 8, seed: int = 0) -> SlotBatch:
    g = torch.Generator().manual_seed(seed)
    labels = torch.full((B, MAX_ROOMS), NUM_LABEL_CLASSES - 1, dtype=torch.long)
    labels[:, :n_rooms] = torch.randint(0, NUM_LABEL_CLASSES - 1, (B, n_rooms), generator=g)
    occupied = labels != NUM_LABEL_CLASSES - 1
    centres = torch.rand(B, MAX_ROOMS, 2, generator=g) * occupied[..., None]
    codes = (torch.rand(B, MAX_ROOMS, D, generator=g) * 2 - 1) * occupied[..., None]
    e = (torch.rand(B, MAX_ROOMS, MAX_ROOMS, generator=g) < 0.2).long()
    e = torch.triu(e, 1)
    e = (e + e.transpose(1, 2)) * (occupied[:, :, None] & occupied[:, None, :])
    return SlotBatch(labels, centres, codes, e, occupied)


def load_model(fresh: bool, variant: str, latent_dim: int) -> tuple[RoomDiffusion, str]:
    if not fresh:
        try:
            from sgpredict.checkpoints import bundled_checkpoint, load_checkpoint
            from sgpredict.rooms.checkpoint import model_from_config

            ckpt = load_checkpoint(bundled_checkpoint("rooms.pt"))
            model = model_from_config(ckpt.config)
            model.load_state_dict(ckpt.state_dict)
            return model, "bundled checkpoints/rooms.pt"
        except Exception as exc:  # no bundled model: benchmark a fresh one of the default size
            print(f"(no bundled room model: {exc}; using a fresh default-size model)")
    net = RoomNetConfig().model_dump()
    return RoomDiffusion(get_variant(variant), latent_dim, net=net), "fresh default size"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, nargs="+", default=[1000, 100, 50])
    ap.add_argument("--train-steps", type=int, default=10)
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 64])
    ap.add_argument(
        "--max-work", type=int, default=10**9,
        help="skip (steps x batch) combinations above this many slot-graphs x steps",
    )  # fmt: skip
    ap.add_argument("--fresh", action="store_true")
    ap.add_argument("--variant", default="cont-label-disc-edge")
    ap.add_argument("--latent-dim", type=int, default=32)
    ap.add_argument("--decode", action="store_true", help="also time generate() end to end")
    ap.add_argument(
        "--guide",
        action="store_true",
        help="also time sampling with the default layout guidance (bundled shape autoencoder)",
    )
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    model, source = load_model(args.fresh, args.variant, args.latent_dim)
    cfg = model.net.cfg
    print(f"room denoiser ({source}): variant {model.variant.name}, "
          f"{model.net.num_parameters() / 1e6:.2f} M parameters, {cfg.num_layers} layers x "
          f"dx {cfg.dx}, de {cfg.de}, dy {cfg.dy}, {cfg.heads} heads; N = {model.max_rooms} slots, "
          f"latent {model.latent_dim}; torch threads {args.threads}")  # fmt: skip

    # Training steps per second (batch 64).
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    batch = synthetic_batch(64, model.latent_dim)
    g = torch.Generator().manual_seed(0)
    for _ in range(2):  # warm-up
        loss = model(batch, g)
        opt.zero_grad()
        loss.backward()
        opt.step()
    t0 = time.perf_counter()
    for _ in range(args.train_steps):
        loss = model(batch, g)
        opt.zero_grad()
        loss.backward()
        opt.step()
    dt = (time.perf_counter() - t0) / args.train_steps
    print(f"training: {1 / dt:.2f} steps/s at batch 64 ({dt:.3f} s per step)")

    # Sampling (network + noise processes only; with --guide also with layout guidance).
    model.eval()
    guidances: list[tuple[str, object]] = [("", None)]
    if args.guide:
        from sgpredict.rooms.guidance import DEFAULT_GUIDANCE, LayoutGuidance
        from sgpredict.rooms.predictor import RoomPredictor

        codec = RoomPredictor.from_checkpoint().codec
        guidances.append((" guided", LayoutGuidance(codec.decode, **DEFAULT_GUIDANCE)))
    for steps in args.steps:
        for B in args.batches:
            if steps * B > args.max_work:
                print(f"sampling {steps:4d} steps, batch {B:2d}: skipped (--max-work)")
                continue
            for name, guidance in guidances:
                gen = torch.Generator().manual_seed(0)
                t0 = time.perf_counter()
                model.sample(B, steps=steps, generator=gen, guidance=guidance)
                dt = time.perf_counter() - t0
                print(f"sampling{name} {steps:4d} steps, batch {B:2d}: {dt:7.2f} s per batch, "
                      f"{dt / B:6.3f} s per scene")  # fmt: skip

    if args.decode:
        from sgpredict.rooms.predictor import RoomPredictor

        pred = RoomPredictor.from_checkpoint()
        for steps in args.steps:
            t0 = time.perf_counter()
            # one sample per scene: docs/benchmarks.md times best-of-K
            scenes = pred.generate(64, seed=0, steps=steps, batch_size=64, candidates=1)
            dt = time.perf_counter() - t0
            rooms = sum(len(s.rooms) for s in scenes)
            print(f"generate() end to end, {steps:4d} steps, 64 scenes ({rooms} rooms): "
                  f"{dt:.1f} s per batch, {dt / 64:.3f} s per scene")  # fmt: skip


if __name__ == "__main__":
    main()
