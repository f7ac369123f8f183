"""One-step denoising quality of the object model on validation rooms, per noise level.

For each t: noise the validation rooms' slots with q(G_t | G_0), run the denoiser once, and
report the median/mean floor-position error (metres) of the estimate x0_hat of the slots that
hold an object, and the accuracy of argmax p_theta(z_0 | G_t) over all slots.

With --sweep STEPS..., also furnish the first --sweep-scenes emptied test scenes with each
number of reverse steps and print the share of objects outside their room (H4's metric).

Run: .venv/bin/python -m experiments.objects_diagnose [--checkpoint PATH] [--scenes 40]
     [--sweep 50 100 200]
"""

from __future__ import annotations

import argparse

import torch

from sgpredict.io.json import load_scenes
from sgpredict.objects.dataset import ObjectRoomDataset
from sgpredict.objects.predictor import ObjectPredictor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=None, help="default: checkpoints/objects.pt")
    parser.add_argument("--data", default="data/synth/val.jsonl")
    parser.add_argument("--scenes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sweep", type=int, nargs="*", default=[], help="reverse step counts")
    parser.add_argument("--sweep-data", default="data/synth/test.jsonl")
    parser.add_argument("--sweep-scenes", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(1)
    predictor = ObjectPredictor.from_checkpoint(args.checkpoint)
    model = predictor.model.eval()
    scenes = []
    for _, scene in load_scenes(args.data):
        scenes.append(scene)
        if len(scenes) >= args.scenes:
            break
    data = ObjectRoomDataset(scenes, predictor.bounds)
    batch = data.batch(list(range(len(data))))
    extent = predictor.bounds.xy_extent
    g = torch.Generator().manual_seed(args.seed)
    print(f"{len(data)} rooms of {len(scenes)} scenes from {args.data}")
    print("   t | xy error of x0_hat (m): median  mean | class accuracy")
    for step in (10, 50, 100, 200, 400, 700):
        t = torch.full((len(data),), step)
        zt = model.discrete.q_sample(batch["labels"], t, generator=g)  # (B, M)
        noise = torch.randn(batch["geometry"].shape, generator=g)  # (B, M, 8)
        xt = model.gaussian.q_sample(batch["geometry"], t, noise=noise)
        with torch.no_grad():
            logits, eps = model.denoiser(zt, xt, t, batch["boundary"], batch["room_label"])
        x0 = model.gaussian.predict_x0(xt, t, eps)  # (B, M, 8)
        present = batch["present"]
        err = (x0[..., :2] - batch["geometry"][..., :2])[present].norm(dim=-1) * extent
        acc = (logits.argmax(-1) == batch["labels"]).float().mean()
        print(f"{step:4d} | {err.median():28.2f} {err.mean():5.2f} | {acc:14.3f}")
    if args.sweep:
        from sgpredict.metrics.objects import object_rooms, single_set_stats

        test = []
        for _, scene in load_scenes(args.sweep_data):
            test.append(scene.model_copy(update={"objects": []}))
            if len(test) >= args.sweep_scenes:
                break
        for steps in args.sweep:
            gen = predictor.furnish_many(test, seed=args.seed, steps=steps)
            st = single_set_stats(object_rooms(gen))
            print(
                f"{steps} steps on {len(test)} test scenes: {st['objects_per_room']:.2f} objects "
                f"per room, {100 * st['outside_share']:.1f} % outside their room"
            )


if __name__ == "__main__":
    main()
