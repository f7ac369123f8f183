"""Training the room model: config, data, the generic loop, the exported checkpoint.

``train_rooms(data_dir, out_dir, cfg, variant, shape_ae)`` reads ``data_dir/train.jsonl`` and
``data_dir/val.jsonl``, encodes every room once in the four 90-degree rotations with the shape
autoencoder (cached in ``out_dir``), trains a :class:`~sgpredict.rooms.model.RoomDiffusion` of
the chosen variant with :func:`sgpredict.train.loop.train_loop` (progress bar, validation
loss, resumable state, seeds, DDP under torchrun) and writes ``out_dir/model.pt`` (a
:mod:`sgpredict.checkpoints` file that :meth:`RoomPredictor.from_checkpoint` loads).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from pydantic import Field

from ..checkpoints import bundled_checkpoint, sha256_file
from ..errors import InputError
from ..train.config import LoopConfig, StrictModel, config_to_dict
from ..train.loop import seed_everything, setup_distributed, train_loop
from .checkpoint import DEFAULT_SAMPLING_STEPS, load_shape_codec, save_room_checkpoint
from .data import batch_from_dict, load_encoded, make_collate
from .encoding import MAX_ROOMS, code_statistics
from .model import RoomDiffusion
from .variants import DEFAULT_VARIANT, get_variant

MODEL_FILE = "model.pt"


class RoomNetConfig(StrictModel):
    """Size of the graph transformer (paper: 8 x 256, dropout 0.1; default sized for a shared
    2-core CPU, see configs/rooms.toml)."""

    num_layers: int = Field(4, ge=1)
    dx: int = Field(128, ge=8)
    de: int = Field(8, ge=1)
    dy: int = Field(64, ge=4)
    heads: int = Field(8, ge=1)
    ffn_x: int = Field(256, ge=8)
    ffn_e: int = Field(16, ge=1)
    ffn_y: int = Field(128, ge=4)
    dropout: float = Field(0.0, ge=0, lt=1)
    attn_dim: int | None = Field(32, ge=1, description="attention score width (None: dx)")


class RoomModelConfig(StrictModel):
    """The room diffusion model: variant, schedule length, network size, decoding defaults."""

    variant: str = DEFAULT_VARIANT
    num_steps: int = Field(1000, ge=2, description="T of the training noise processes")
    max_rooms: int = Field(MAX_ROOMS, ge=2)
    padding_geometry_weight: float = Field(1.0, ge=0)
    x0_loss_weight: float = Field(
        0.0, ge=0, description="extra x_0 cross-entropy on discrete parts (ours; paper 0)"
    )
    geometry_target: Literal["eps", "x0", "v"] = Field(
        "eps", description="what the geometry head predicts (paper: eps; x0 / v are ours)"
    )
    geometry_snr_clip: tuple[float, float] = Field(
        (1.0, 5.0), description="x0 / v only: x_0 loss weight SNR(t) clamped to [lo, hi]"
    )
    pairwise_geometry: bool = Field(
        False, description="centre gaps of every pair as edge input (ours)"
    )
    normalise_codes: bool = Field(
        False, description="diffuse standardised shape codes (ours; see NormalisedCodec)"
    )
    centre_loss_weight: float = Field(
        1.0, gt=0, description="ours: weight of each centre channel against a code channel"
    )
    sampling_steps: int = Field(DEFAULT_SAMPLING_STEPS, ge=1, description="default reverse steps")
    manhattan: bool = Field(True, description="axis-aligned post-processing when decoding")
    net: RoomNetConfig = Field(default_factory=RoomNetConfig)


class RoomsTrainConfig(StrictModel):
    """``configs/rooms.toml``: [model], [model.net] and [train] (the generic loop)."""

    model: RoomModelConfig = Field(default_factory=RoomModelConfig)
    train: LoopConfig = Field(default_factory=LoopConfig)


def _loss_fn(model: torch.nn.Module, batch: dict, generator: torch.Generator) -> torch.Tensor:
    return model(batch_from_dict(batch), generator)


def train_rooms(
    data_dir: str | Path,
    out_dir: str | Path,
    cfg: RoomsTrainConfig,
    shape_ae: Any = None,
    resume: bool = False,
    show_progress: bool = True,
) -> dict[str, Any]:
    """Train a room model; returns a JSON-like summary (rank 0 writes ``out_dir/model.pt``).

    ``shape_ae``: the shape autoencoder checkpoint (default: the bundled one) or a codec
    object (tests).
    """
    data = Path(data_dir)
    out = Path(out_dir)
    for split in ("train", "val"):
        if not (data / f"{split}.jsonl").is_file():
            raise InputError(f"{data}: no {split}.jsonl (expected train.jsonl and val.jsonl)")
    variant = get_variant(cfg.model.variant)
    if cfg.train.num_threads is not None:
        torch.set_num_threads(cfg.train.num_threads)
    if shape_ae is not None and hasattr(shape_ae, "encode_polygons"):
        codec, ae_path = shape_ae, None
        ae_sha = str(getattr(codec, "sha256", None) or type(codec).__name__)
    else:
        ae_path = Path(shape_ae) if shape_ae is not None else bundled_checkpoint("shape_ae.pt")
        codec = load_shape_codec(ae_path)
        ae_sha = sha256_file(ae_path)
    info = setup_distributed(cfg.train.device)
    t0 = time.monotonic()
    out.mkdir(parents=True, exist_ok=True)
    train_items, train_info = load_encoded(
        data / "train.jsonl", codec, ae_sha, cache_dir=out, max_rooms=cfg.model.max_rooms
    )
    val_items, val_info = load_encoded(
        data / "val.jsonl", codec, ae_sha, cache_dir=out, max_rooms=cfg.model.max_rooms
    )
    encode_s = time.monotonic() - t0
    if not train_items:
        raise InputError(f"{data / 'train.jsonl'}: no usable training scenes")
    code_stats: dict[str, Any] = {}
    if cfg.model.normalise_codes:
        mean, scale = code_statistics(np.concatenate([e.codes for e in train_items], axis=1))
        for item in (*train_items, *val_items):
            item.codes = ((item.codes - mean) / scale).astype(np.float32)
        code_stats = {"code_mean": [float(v) for v in mean], "code_scale": scale}
    seed_everything(cfg.train.seed)
    m = cfg.model
    model = RoomDiffusion(
        variant,
        latent_dim=int(codec.latent_dim),
        max_rooms=m.max_rooms,
        num_steps=m.num_steps,
        net=m.net.model_dump(),
        padding_geometry_weight=m.padding_geometry_weight,
        x0_loss_weight=m.x0_loss_weight,
        geometry_target=m.geometry_target,
        geometry_snr_clip=m.geometry_snr_clip,
        pairwise_geometry=m.pairwise_geometry,
        centre_loss_weight=m.centre_loss_weight,
    )
    result = train_loop(
        model,
        _loss_fn,
        train_items,
        make_collate(m.max_rooms),
        cfg.train,
        out,
        val_items=val_items or None,
        resume=resume,
        description=f"rooms {variant.name}",
        show_progress=show_progress,
        dist_info=info,
    )
    summary: dict[str, Any] = {
        "variant": variant.name,
        "steps": result.steps,
        "train_loss": result.train_loss,
        "val_loss": result.val_loss,
        "wall_seconds": round(result.wall_seconds, 1),
        "encode_seconds": round(encode_s, 1),
        "stopped_by_budget": result.stopped_by_budget,
        "world_size": result.world_size,
        "rank": info.rank,
        "parameters": model.net.num_parameters(),
        "train_scenes": len(train_items),
        "val_scenes": len(val_items),
        "data": str(data),
        "shape_ae": None if ae_path is None else str(ae_path),
        "shape_ae_sha256": ae_sha,
    }
    if info.is_main:
        meta = {
            **{k: v for k, v in summary.items() if k != "rank"},
            "train_data_info": train_info,
            "config": config_to_dict(cfg),
        }
        sha = save_room_checkpoint(
            out / MODEL_FILE,
            model,
            meta=meta,
            manhattan=m.manhattan,
            default_steps=m.sampling_steps,
            shape_ae_sha256=ae_sha,
            **code_stats,
        )
        summary["model"] = str(out / MODEL_FILE)
        summary["sha256"] = sha
    return summary
