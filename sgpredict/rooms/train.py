"""Training the room model: config, data, the generic loop, the exported checkpoint.

``train_rooms(data_dir, out_dir, cfg, variant, shape_ae)`` reads ``data_dir/train.jsonl`` and
``data_dir/val.jsonl``, encodes every room once in the four 90-degree rotations with the shape
autoencoder (cached in ``out_dir``), trains a :class:`~sgpredict.rooms.model.RoomDiffusion` of
the chosen variant with :func:`sgpredict.train.loop.train_loop` (progress bar, validation
loss, resumable state, seeds, DDP under torchrun) and writes ``out_dir/model.pt`` (a
:mod:`sgpredict.checkpoints` file that :meth:`RoomPredictor.from_checkpoint` loads).

The conditional denoiser (``model.conditional = true``, ours) trains on scenes masked on the
fly (``[masking]``, :func:`sgpredict.rooms.data.make_conditional_collate`), usually
fine-tuned from an unconditional checkpoint (``init``): its weights are loaded and the new
observation inputs, zero-initialised, start as a no-op, and the fine-tune keeps that
checkpoint's code standardisation. With ``model.reference = true`` the denoiser is also told
the retrieved layout of its input (``[masking] reference``; the retrieval comes from the
caller, ``reference_source``). ``snapshot_every`` > 0 also writes
``out_dir/model_stepNNNNNN.pt`` (averaged weights) at every multiple of that many steps, for
a learning curve; the run stays resumable across them.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from pydantic import Field, model_validator

from ..checkpoints import bundled_checkpoint, load_checkpoint, sha256_file
from ..errors import InputError
from ..train.config import LoopConfig, StrictModel, config_to_dict
from ..train.loop import seed_everything, setup_distributed, train_loop
from .checkpoint import DEFAULT_SAMPLING_STEPS, load_shape_codec, save_room_checkpoint
from .data import (
    MaskingOptions,
    PoolReference,
    ReferenceSource,
    attach_pool,
    batch_from_dict,
    load_encoded,
    make_collate,
    make_conditional_collate,
    observation_from_dict,
)
from .encoding import MAX_ROOMS, code_statistics
from .model import RoomDiffusion, room_model_from_config
from .observation import node_features, reference_warm_start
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
    conditional: bool = Field(
        False, description="ours: the denoiser sees the observation (rooms.observation)"
    )
    reference: bool = Field(
        False,
        description="ours: a conditional denoiser that also sees the retrieved layout of its "
        "input (the reference channels of rooms.observation)",
    )
    net: RoomNetConfig = Field(default_factory=RoomNetConfig)

    @model_validator(mode="after")
    def _reference_needs_observation(self) -> RoomModelConfig:
        if self.reference and not self.conditional:
            raise ValueError("reference = true needs conditional = true")
        return self


#: [masking] keys that shape the pool rather than the drawing of examples.
_POOL_ONLY = ("pool_patches", "pool_walks", "pool_seed", "pool_workers",
              "reference_patches", "reference_walks", "reference_candidates")  # fmt: skip


class MaskingConfig(StrictModel):
    """``[masking]``: how conditional examples are drawn (see rooms.data.MaskingOptions)."""

    drop: float = Field(0.15, ge=0, description="condition dropped (serves generation)")
    patch: float = Field(0.3, ge=0, description="rectangular-patch protocol")
    walk: float = Field(0.3, ge=0, description="robot-like walk over the room graph")
    full: float = Field(0.1, ge=0, description="every room observed")
    one_hidden: float = Field(0.15, ge=0, description="one room hidden")
    all_labels: float = Field(0.5, ge=0, le=1)
    label_keep: tuple[float, float] = (0.2, 1.0)
    no_objects: float = Field(0.2, ge=0, le=1)
    all_objects: float = Field(0.6, ge=0, le=1)
    room_objects: float = Field(0.7, ge=0, le=1)
    door_known: float = Field(0.5, ge=0, le=1)
    hidden_known: float = Field(0.2, ge=0, le=1)
    frame: Literal["seen", "estimate"] = Field(
        "seen",
        description="frame of examples with a frontier: the seen outlines' centre or an "
        "estimate of the building's",
    )
    frame_error: float = Field(2.0, ge=0, description="estimate: per-axis error s.d. (metres)")
    pool_patches: int = Field(6, ge=0, description="pooled patch masks per training scene")
    pool_walks: int = Field(10, ge=0, description="pooled walks per training scene")
    pool_seed: int = 0
    pool_workers: int = Field(1, ge=1, description="processes that build the pool")
    reference: float = Field(
        0.0, ge=0, le=1,
        description="reference models: share of patch and walk examples told their retrieved "
        "layout (leave-one-out retrieval over the training split, pooled)",
    )  # fmt: skip
    reference_match: float = Field(
        4.0, ge=0, description="a loose retrieved room shares a slot with a hidden room this near"
    )
    reference_patches: int = Field(2, ge=0, description="pooled patch masks given a layout")
    reference_walks: int = Field(3, ge=0, description="pooled walks given a layout")
    reference_candidates: int = Field(20, ge=1, description="training scenes aligned per input")

    def options(self) -> MaskingOptions:
        fields = self.model_dump(exclude=set(_POOL_ONLY))
        fields["label_keep"] = tuple(fields["label_keep"])
        return MaskingOptions(**fields)


class RoomsTrainConfig(StrictModel):
    """``configs/rooms.toml``: [model], [model.net], [masking] and [train] (the generic loop);
    top-level ``init`` (a checkpoint to fine-tune from) and ``snapshot_every``."""

    init: str | None = Field(None, description="room checkpoint whose weights start the run")
    snapshot_every: int = Field(0, ge=0, description="model_stepNNNNNN.pt every N steps (0: off)")
    model: RoomModelConfig = Field(default_factory=RoomModelConfig)
    masking: MaskingConfig = Field(default_factory=MaskingConfig)
    train: LoopConfig = Field(default_factory=LoopConfig)


def _loss_fn(model: torch.nn.Module, batch: dict, generator: torch.Generator) -> torch.Tensor:
    obs = observation_from_dict(batch)
    if obs is None:
        return model(batch_from_dict(batch), generator)
    return model(batch_from_dict(batch), generator, observation=obs)


def _load_init(model: RoomDiffusion, path: Path) -> dict[str, Any]:
    """Load the weights of a room checkpoint into ``model``: every weight of the checkpoint
    must fit; the only ones it may lack are the observation inputs (kept at zero). A
    conditional checkpoint without reference inputs starts a model with them: the first layer
    of its observation input gets weights for the reference channels from its seen-room
    channels (:func:`~sgpredict.rooms.observation.reference_warm_start`); without a retrieved
    layout the model is the checkpoint's."""
    ckpt = load_checkpoint(path)
    try:
        source = room_model_from_config(ckpt.config)
    except (KeyError, ValueError) as exc:
        raise InputError(f"{path}: not a room-model checkpoint ({exc})") from exc
    if source.variant.name != model.variant.name or source.latent_dim != model.latent_dim:
        raise InputError(f"{path}: variant or code size differs from the configured model")
    state = dict(ckpt.state_dict)
    if model.reference and source.observation and not source.reference:
        key = "net.cond_x.0.weight"  # (hidden, F without the reference channels)
        old = state[key]
        if old.shape[1] != node_features(model.latent_dim):
            raise InputError(f"{path}: its observation input does not fit this layout")
        state[key] = torch.cat([old, reference_warm_start(old, model.latent_dim)], dim=1)
    try:
        missing, unexpected = model.load_state_dict(state, strict=False)
    except RuntimeError as exc:
        raise InputError(f"{path}: weights do not fit the configured model ({exc})") from exc
    bad = [k for k in missing if not k.startswith(("net.cond_x.", "net.cond_e."))]
    if bad or unexpected:
        raise InputError(f"{path}: weights do not fit the configured model "
                         f"(missing {bad[:3]}, unexpected {list(unexpected)[:3]})")  # fmt: skip
    return {"init": str(path), "init_sha256": ckpt.sha256, "config": ckpt.config}


def train_rooms(
    data_dir: str | Path,
    out_dir: str | Path,
    cfg: RoomsTrainConfig,
    shape_ae: Any = None,
    resume: bool = False,
    show_progress: bool = True,
    reference_source: ReferenceSource | None = None,
) -> dict[str, Any]:
    """Train a room model; returns a JSON-like summary (rank 0 writes ``out_dir/model.pt``).

    ``shape_ae``: the shape autoencoder checkpoint (default: the bundled one) or a codec
    object (tests). ``reference_source`` (a model with ``reference = true``): retrieval over
    the usable scenes of ``data_dir/train.jsonl`` in order (entry i = scene i, left out of
    its own retrievals).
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
    m = cfg.model
    pool_info: dict[str, Any] = {}
    if m.reference and (not m.conditional or reference_source is None):
        raise InputError("model.reference needs model.conditional and a retrieval source")
    if m.conditional:
        mk = cfg.masking
        for split, items in (("train", train_items), ("val", val_items)):
            ref = None
            if m.reference:
                ref = PoolReference(
                    reference_source, mk.reference_patches, mk.reference_walks,
                    leave_one_out=split == "train", key=f"c{mk.reference_candidates}",
                )  # fmt: skip
            pool_info[split] = attach_pool(
                data / f"{split}.jsonl", items, out, seed=mk.pool_seed, patches=mk.pool_patches,
                walks=mk.pool_walks, workers=mk.pool_workers, max_rooms=m.max_rooms,
                reference=ref,
            )  # fmt: skip
    init_path = Path(cfg.init) if cfg.init else None
    init_cfg: dict[str, Any] = {}
    if init_path is not None:
        init_cfg = load_checkpoint(init_path).config
        if init_cfg.get("shape_ae_sha256") and init_cfg["shape_ae_sha256"] != ae_sha:
            raise InputError(f"{init_path}: trained with another shape autoencoder")
    code_stats: dict[str, Any] = {}
    if cfg.model.normalise_codes:
        if init_cfg.get("code_mean") is not None:  # keep the initial model's standardisation
            mean = np.asarray(init_cfg["code_mean"], dtype=np.float32)
            scale = float(init_cfg["code_scale"])
        else:
            mean, scale = code_statistics(np.concatenate([e.codes for e in train_items], axis=1))
        for item in (*train_items, *val_items):
            item.codes = ((item.codes - mean) / scale).astype(np.float32)
        code_stats = {"code_mean": [float(v) for v in mean], "code_scale": scale}
    seed_everything(cfg.train.seed)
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
        observation=m.conditional,
        reference=m.reference,
    )
    init_info = _load_init(model, init_path) if init_path is not None else {}
    init_info.pop("config", None)
    collate_fn = (
        make_conditional_collate(m.max_rooms, cfg.masking.options(), with_reference=m.reference)
        if m.conditional
        else make_collate(m.max_rooms)
    )

    def export(path: Path, result_meta: dict[str, Any]) -> str:
        meta = {**result_meta, "config": config_to_dict(cfg), **init_info}
        extra = dict(code_stats)
        if model.observation:
            extra["observation"] = model.observation_config()
        return save_room_checkpoint(
            path, model, meta=meta, manhattan=m.manhattan, default_steps=m.sampling_steps,
            shape_ae_sha256=ae_sha, **extra,
        )  # fmt: skip

    every = cfg.snapshot_every
    done = _resumed_step(out) if resume else 0
    resume_now = resume
    while True:
        # one segment up to the next snapshot (or the end); the loop resumes from its state
        target = cfg.train.steps
        if every > 0:
            target = min(target, (done // every + 1) * every)
        seg = cfg.train.model_copy(update={"steps": target})
        result = train_loop(
            model,
            _loss_fn,
            train_items,
            collate_fn,
            seg,
            out,
            val_items=val_items or None,
            resume=resume_now,
            description=f"rooms {variant.name}",
            show_progress=show_progress,
            dist_info=info,
        )
        done, resume_now = result.steps, True
        if every > 0 and done == target and done % every == 0 and info.is_main:
            export(out / f"model_step{done:06d}.pt", {"steps": done,
                   "val_loss": result.val_loss, "train_loss": result.train_loss})  # fmt: skip
        if result.stopped_by_budget or done >= cfg.train.steps or every == 0:
            break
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
        "conditional": m.conditional,
        **init_info,
    }
    if pool_info:
        summary["observation_pool"] = pool_info
    if info.is_main:
        meta = {
            **{k: v for k, v in summary.items() if k != "rank"},
            "train_data_info": train_info,
        }
        sha = export(out / MODEL_FILE, meta)
        summary["model"] = str(out / MODEL_FILE)
        summary["sha256"] = sha
    return summary


def _resumed_step(out: Path) -> int:
    """The step a resumable state in ``out`` has reached (0 when there is none)."""
    from ..train.loop import STATE_FILE

    path = out / STATE_FILE
    if not path.is_file():
        return 0
    try:
        return int(torch.load(path, map_location="cpu", weights_only=True)["step"])
    except Exception:
        return 0  # train_loop reports the unreadable state itself
