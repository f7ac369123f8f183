"""Training the object-layer model (``sgpredict train objects``) with the shared loop.

Reads ``train.jsonl`` and ``val.jsonl`` of a data folder, fits the scaling bounds on the
training rooms, trains :class:`~sgpredict.objects.model.ObjectLayoutDiffusion` with
:func:`sgpredict.train.loop.train_loop` (progress bar, validation, resumable state, DDP under
torchrun, wall-time budget) and exports ``objects.pt``: the weights, the config to rebuild the
model, the bounds, and provenance (data, steps, wall time, losses).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydantic import Field

from ..checkpoints import save_checkpoint
from ..errors import InputError
from ..io.json import load_scenes
from ..models.object_denoiser import ObjectDenoiserConfig
from ..schema import SceneGraph
from ..train.config import LoopConfig, StrictModel, config_to_dict
from ..train.loop import seed_everything, setup_distributed, train_loop
from .counts import CountPrior
from .dataset import ObjectRoomDataset
from .encoding import EncodedRoom, ObjectBounds, augment_batch, collate
from .guidance import DEFAULT_OBJECT_GUIDANCE
from .model import ObjectLayoutDiffusion, ObjectModelConfig
from .placement import centre_snap_settings, wall_snap_settings
from .predictor import CHECKPOINT_KIND

MODEL_FILE = "objects.pt"


class ObjectNetSection(StrictModel):
    """Network and diffusion hyper-parameters (see ObjectDenoiserConfig, ObjectModelConfig)."""

    width: int = Field(96, ge=8)
    cond_width: int = Field(64, ge=8)
    layers: int = Field(4, ge=1)
    heads: int = Field(4, ge=1)
    ffn: int = Field(384, ge=8)
    pointnet_width: int = Field(128, ge=8)
    n_context_points: int = Field(16, ge=0)
    dropout: float = Field(0.1, ge=0, lt=1)
    num_steps: int = Field(1000, ge=2, description="T of both diffusion processes")
    lambda_class: float = Field(1.0, ge=0)
    lambda_geometry: float = Field(1.0, ge=0)
    lambda_x0: float = Field(0.2, ge=0, description="extra x_0 cross-entropy on the classes")
    sample_steps: int = Field(100, ge=1, description="default respaced reverse steps")
    init_from: str | None = Field(
        None,
        description="start from the weights (and scaling bounds) of this object checkpoint; "
        "its network must have the same hyper-parameters",
    )

    def to_model_config(self) -> ObjectModelConfig:
        return ObjectModelConfig(
            denoiser=ObjectDenoiserConfig(
                width=self.width,
                cond_width=self.cond_width,
                layers=self.layers,
                heads=self.heads,
                ffn=self.ffn,
                pointnet_width=self.pointnet_width,
                n_context_points=self.n_context_points,
                dropout=self.dropout,
            ),
            num_steps=self.num_steps,
            lambda_class=self.lambda_class,
            lambda_geometry=self.lambda_geometry,
            lambda_x0=self.lambda_x0,
            sample_steps=self.sample_steps,
        )


class ObjectDataSection(StrictModel):
    """Training-data options."""

    rotate: bool = Field(True, description="random 90-degree turns of each room")
    xy_scaling: str = Field(
        "dataset",
        pattern="^(dataset|room)$",
        description="floor positions scaled by the training-set bound or the room's own extent",
    )
    max_train_scenes: int | None = Field(None, ge=1, description="use only the first N scenes")


class ObjectTrainConfig(StrictModel):
    """The whole ``configs/objects.toml``: [model], [data], [train]."""

    model: ObjectNetSection = Field(default_factory=ObjectNetSection)
    data: ObjectDataSection = Field(default_factory=ObjectDataSection)
    train: LoopConfig = Field(default_factory=LoopConfig)


def _read_split(folder: Path, split: str, limit: int | None = None) -> list[SceneGraph]:
    path = folder / f"{split}.jsonl"
    if not path.is_file():
        raise InputError(f"{path}: split file not found (expected {split}.jsonl in {folder})")
    scenes = []
    for _name, scene in load_scenes(path):
        scenes.append(scene)
        if limit is not None and len(scenes) >= limit:
            break
    return scenes


def _init_checkpoint(cfg: ObjectTrainConfig):
    """The checkpoint named by ``model.init_from``, checked against the configured network."""
    from ..checkpoints import load_checkpoint

    ckpt = load_checkpoint(cfg.model.init_from)
    if ckpt.config.get("kind") != CHECKPOINT_KIND:
        raise InputError(f"{cfg.model.init_from}: not an object-layer checkpoint")
    want = cfg.model.to_model_config().to_dict()["denoiser"]
    have = ckpt.config.get("model", {}).get("denoiser", {})
    if {k: v for k, v in have.items() if k != "dropout"} != {
        k: v for k, v in want.items() if k != "dropout"
    }:
        raise InputError(
            f"{cfg.model.init_from}: its network differs from the configured one "
            "(set the [model] sizes to the checkpoint's)"
        )
    return ckpt


def make_collate(rotate: bool):
    """The loop's ``collate(items, rng)``: stack rooms, then permute slots (and turn rooms)."""

    def _collate(items: list[EncodedRoom], rng: np.random.Generator) -> dict[str, torch.Tensor]:
        g = torch.Generator().manual_seed(int(rng.integers(0, 2**62)))
        return augment_batch(collate(items), g, rotate=rotate)

    return _collate


def object_loss(model: torch.nn.Module, batch: dict[str, torch.Tensor], g: torch.Generator):
    """The loop's ``loss_fn``: the model's forward pass returns the loss terms."""
    return model(batch, g)["loss"]


def train_objects(
    data: str | Path,
    out: str | Path,
    cfg: ObjectTrainConfig,
    resume: bool = False,
    show_progress: bool = True,
) -> dict[str, Any]:
    """Train on ``data/train.jsonl`` (validate on ``data/val.jsonl``); write ``out/objects.pt``.

    Returns a JSON-like summary (steps, wall seconds, losses, model path, rank).
    """
    folder = Path(data)
    train_scenes = _read_split(folder, "train", cfg.data.max_train_scenes)
    val_path = folder / "val.jsonl"
    val_scenes = _read_split(folder, "val") if val_path.is_file() else []
    init = _init_checkpoint(cfg) if cfg.model.init_from else None
    if init is not None:
        bounds = ObjectBounds.from_dict(init.config["bounds"])  # the weights' own scaling
    else:
        bounds = ObjectBounds.fit(train_scenes).with_xy_mode(cfg.data.xy_scaling)
    train_set = ObjectRoomDataset(train_scenes, bounds)
    val_set = ObjectRoomDataset(val_scenes, bounds) if val_scenes else None
    if len(train_set) == 0:
        raise InputError(f"{folder}/train.jsonl: no room with a known category")

    info = setup_distributed(cfg.train.device)
    seed_everything(cfg.train.seed)
    model_cfg = cfg.model.to_model_config()
    model = ObjectLayoutDiffusion(model_cfg)
    if init is not None:
        model.load_state_dict(init.state_dict)
    result = train_loop(
        model,
        object_loss,
        train_set.rooms,
        make_collate(cfg.data.rotate),
        cfg.train,
        out,
        val_items=val_set.rooms if val_set is not None else None,
        resume=resume,
        description="train objects",
        show_progress=show_progress,
        dist_info=info,
    )
    model_path = Path(out) / MODEL_FILE
    summary: dict[str, Any] = {
        "steps": result.steps,
        "wall_seconds": round(result.wall_seconds, 1),
        "train_loss": result.train_loss,
        "val_loss": result.val_loss,
        "stopped_by_budget": result.stopped_by_budget,
        "train_rooms": len(train_set),
        "val_rooms": len(val_set) if val_set is not None else 0,
        "parameters": model.denoiser.num_parameters(),
        "model": str(model_path),
        "rank": info.rank,
        "world_size": result.world_size,
    }
    if info.is_main:
        config = {
            "kind": CHECKPOINT_KIND,
            "model": model_cfg.to_dict(),
            "bounds": bounds.to_dict(),
            "train": config_to_dict(cfg),
            # sampling settings read by ObjectPredictor.from_state
            "count_prior": CountPrior.fit(train_scenes).to_dict(),
            "guidance": dict(DEFAULT_OBJECT_GUIDANCE),
            "wall_snap": wall_snap_settings(train_scenes),
            "centre_snap": centre_snap_settings(train_scenes),
        }
        meta = {
            "data": str(folder),
            "train_scenes": len(train_scenes),
            **{k: v for k, v in summary.items() if k not in ("model", "rank")},
            "truncated_rooms": train_set.truncated,
        }
        meta = {k: v for k, v in meta.items() if v is None or not isinstance(v, float) or v == v}
        save_checkpoint(model_path, model.state_dict(), config, meta)
    return summary
