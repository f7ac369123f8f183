"""Export the last iterate or the EMA of a training run's weights as a room checkpoint.

A run trained with ``train.ema_decay > 0`` exports the average (``OUT/model.pt``); its
``train_state.pt`` also keeps the last optimizer iterate (``model``) and the average (``ema``).
This writes either one as a checkpoint with the config of ``--template`` (the run's own
``model.pt`` once it exists; for a run still training, a checkpoint of the same architecture,
codec and data, e.g. ``checkpoints/rooms.pt``), so that both can be evaluated the same way:

    .venv/bin/python -m tools.state_weights runs/rooms_v5 --weights model \\
        --template runs/rooms_v5/model.pt --out runs/v5_last.pt
    .venv/bin/python -m benchmarks.rooms_quality runs/v5_last.pt --out runs/q_last ...
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from sgpredict.checkpoints import load_checkpoint, save_checkpoint


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="training output folder (with train_state.pt)")
    ap.add_argument("--weights", choices=("model", "ema"), required=True,
                    help="model: the last iterate; ema: the average")  # fmt: skip
    ap.add_argument("--template", required=True, help="checkpoint whose config to use")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    state = torch.load(Path(args.run) / "train_state.pt", map_location="cpu", weights_only=True)
    if args.weights not in state:
        raise SystemExit(f"{args.run}: the training state keeps no {args.weights!r} weights")
    template = load_checkpoint(args.template)
    weights = state[args.weights]
    if set(weights) != set(template.state_dict):
        raise SystemExit(f"{args.template}: another architecture than the run's")
    meta = {
        **template.meta,
        "exported_from": str(Path(args.run) / "train_state.pt"),
        "weights": args.weights,
        "step": int(state["step"]),
        "template_sha256": template.sha256,
    }
    sha = save_checkpoint(args.out, weights, template.config, meta)
    print(f"{args.out}: step {int(state['step'])}, {args.weights} weights, sha256 {sha}")


if __name__ == "__main__":
    main()
