"""How well a room checkpoint recovers clean geometry from one noisy step, per noise level.

For ``--n`` validation scenes (no augmentation) and each step t of ``--t``, noise G_0 to G_t
(geometry Gaussian, labels/edges by the model's own processes), run the network once, and turn
its geometry output into the clean estimate x0_hat. Prints, per t: the median error of room
centres in metres, the same for x_t itself (what a network that learnt nothing would give),
the RMS error of the (diffused, possibly standardised) shape codes, and the mean squared error
of the implied noise estimate on real and on padding slots. A good denoiser beats x_t clearly
at every t and approaches the spread of the data at large t.

Usage:
    .venv/bin/python -m experiments.rooms_denoise checkpoints/rooms.pt --data data/synth/val.jsonl
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from sgpredict.io.json import load_scenes
from sgpredict.rooms.data import batch_from_dict, encode_dataset, make_collate
from sgpredict.rooms.encoding import CENTRE_SCALE
from sgpredict.rooms.model import GraphState
from sgpredict.rooms.predictor import RoomPredictor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--data", default="data/synth/val.jsonl")
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--t", type=int, nargs="+", default=[0, 5, 25, 50, 100, 200, 400, 700, 950])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    pred = RoomPredictor.from_checkpoint(args.checkpoint)
    m = pred.model
    scenes = [s for _, s in zip(range(args.n), load_scenes(args.data), strict=False)]
    scenes = [s for _, s in scenes]
    items, _ = encode_dataset(scenes, pred.codec, rotations=(0,), max_rooms=m.max_rooms)
    b = batch_from_dict(make_collate(m.max_rooms, augment=False)(items, np.random.default_rng(0)))
    x0 = m.clean_state(b)
    occ = b.occupied
    g = torch.Generator().manual_seed(args.seed)
    rows = []
    for step in args.t:
        t = torch.full((len(items),), step, dtype=torch.long)
        noise = torch.randn(x0.geometry.shape, generator=g)
        xt = m.gauss.q_sample(x0.geometry, t, noise)
        labels = m.label_process.q_sample(x0.labels, t, g) if m.label_process else x0.labels
        edges = m.edge_process.q_sample(x0.edges, t, g) if m.edge_process else x0.edges
        with torch.no_grad():
            _, out, _ = m.denoise(GraphState(labels, xt, edges), t)
        x0_hat = m.gauss.x0_from_output(xt, t, out, m.geometry_target)
        eps_hat = (xt - m.gauss.sqrt_abar[step].item() * x0_hat) / m.gauss.sqrt_1m_abar[step].item()
        centre_err = (x0_hat[..., :2] - x0.geometry[..., :2]).norm(dim=-1) * CENTRE_SCALE
        xt_err = (xt[..., :2] / m.gauss.sqrt_abar[step].item() - x0.geometry[..., :2]).norm(dim=-1)
        code_err = (x0_hat[..., 2:] - x0.geometry[..., 2:]).pow(2).mean(-1).sqrt()
        eps_mse = (eps_hat - noise).pow(2).mean(-1)
        rows.append(
            {
                "t": step,
                "centre_err_m": round(float(centre_err[occ].median()), 3),
                "x_t_centre_err_m": round(float(xt_err[occ].median() * CENTRE_SCALE), 3),
                "code_rms": round(float(code_err[occ].median()), 4),
                "eps_mse_rooms": round(float(eps_mse[occ].mean()), 4),
                "eps_mse_padding": round(float(eps_mse[~occ].mean()), 4),
            }
        )
    spread = (x0.geometry[..., :2][occ] * CENTRE_SCALE).norm(dim=-1).median()
    result = {
        "checkpoint": args.checkpoint,
        "geometry_target": m.geometry_target,
        "scenes": len(items),
        "centre_spread_m": round(float(spread), 3),
        "rows": rows,
    }
    if args.json:
        print(json.dumps(result))
        return
    print(
        f"{args.checkpoint} (target {m.geometry_target}, {len(items)} scenes; median |centre| "
        f"{result['centre_spread_m']} m)"
    )
    print(
        f"{'t':>5} {'centre err m':>13} {'x_t err m':>10} {'code rms':>9} {'eps mse':>8} {'pad':>8}"
    )
    for r in rows:
        print(
            f"{r['t']:>5} {r['centre_err_m']:>13} {r['x_t_centre_err_m']:>10} "
            f"{r['code_rms']:>9} {r['eps_mse_rooms']:>8} {r['eps_mse_padding']:>8}"
        )


if __name__ == "__main__":
    main()
