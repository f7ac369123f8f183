"""Shared training machinery: TOML configs (:mod:`.config`) and the generic loop (:mod:`.loop`).

Model-specific trainers live next to their predictors (rooms/, objects/, models/shape_ae) and
call :func:`sgpredict.train.loop.train_loop` with their own ``collate`` and ``loss_fn``.
"""

from .config import LoopConfig, StrictModel, config_to_dict, load_config, parse_override
from .ema import ShadowWeights
from .loop import (
    DistInfo,
    TrainResult,
    evaluate_loss,
    move_to,
    resolve_device,
    seed_everything,
    setup_distributed,
    train_loop,
)

__all__ = [
    "DistInfo",
    "LoopConfig",
    "ShadowWeights",
    "StrictModel",
    "TrainResult",
    "config_to_dict",
    "evaluate_loss",
    "load_config",
    "move_to",
    "parse_override",
    "resolve_device",
    "seed_everything",
    "setup_distributed",
    "train_loop",
]
